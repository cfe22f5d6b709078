"""Logging blocks of recording rows to rerun in columns: the one path of the live sink and of
the replay of a recording.

A block is an N x C array of rows in the recording's layout (:data:`hgcli.recording.COLUMNS`,
one row per control tick, as :func:`hgcli.sinks.tick_row` makes them). Every entity gets one
``send_columns`` call per block, so the cost is per block, not per tick. The bodies' poses need
forward kinematics and are decimated to ``link_rate_hz``; everything else is logged at every
tick.
"""

from __future__ import annotations

import logging
from typing import Any

import numpy as np
from numpy.typing import NDArray

from hgcli.config import ToolConfig
from hgcli.kinematics import Kinematics
from hgcli.recording import COLUMNS
from hgcli.robot_model import JointLimits, read_robot_model
from hgcli.viz import robot, scene
from hgcli.viz.frames import matrices_to_xyzw, multiply_xyzw, rotate_xyzw, wxyz_to_xyzw

log = logging.getLogger(__name__)

Array = NDArray[np.float64]
_W = ["fx", "fy", "fz", "tx", "ty", "tz"]
TRACE_RADIUS = 0.0008  # [m]; narrower than the nominal band (scene.NOMINAL_RADIUS)


class RowLogger:
    """Logs recording rows of one run to a rerun stream.

    Args:
        rec: the ``rerun.RecordingStream``.
        tool: the tool config of the run (TCP, sensor pose, centre of mass).
        model_path: the robot's MJCF; None: the shipped iiwa 7.
        limits: joint limits for the range plot; None: read from the model.
        link_rate_hz: rate of the bodies' poses [Hz].
        columns: the column names of the rows (a recording's header).
    """

    def __init__(self, rec: Any, tool: ToolConfig, model_path: Any = None,
                 limits: JointLimits | None = None, link_rate_hz: float = 50.0,
                 columns: tuple[str, ...] = COLUMNS) -> None:
        self.rec = rec
        self.tool = tool
        self.geometry = robot.with_tool(robot.read_geometry(model_path), tool)
        self.bodies = robot.body_names(self.geometry)
        # Its own Kinematics: the loop's instance is not shared across threads.
        self.kinematics = Kinematics(model_path=model_path)
        model = read_robot_model(model_path)
        self.limits = limits or model.limits
        self.joint_names = model.joint_names
        self._q_columns = [f"q_meas_{i}" for i in range(1, model.n_joints + 1)]
        self.link_period = 1.0 / link_rate_hz
        self._col = {name: i for i, name in enumerate(columns)}
        T_flange_tcp, T_flange_sensor = tool.tcp.matrix(), tool.sensor.matrix()
        T_tcp_sensor = np.linalg.inv(T_flange_tcp) @ T_flange_sensor
        self._q_tcp_sensor = matrices_to_xyzw(T_tcp_sensor[:3, :3])[0]
        self._p_tcp_sensor = T_tcp_sensor[:3, 3]
        self.p_start: Array | None = None
        self._next_link_time = -np.inf
        self._last_group: tuple[int, int] | None = None
        self._ticks = 0
        self.rows_logged = 0

    # -- helpers ---------------------------------------------------------------------------
    def _c(self, rows: Array, name: str) -> Array:
        return rows[:, self._col[name]]

    def _block(self, rows: Array, names: list[str]) -> Array:
        return rows[:, [self._col[n] for n in names]]

    def _scalars(self, path: str, index: list[Any], values: Array) -> None:
        import rerun as rr

        n, k = values.shape
        self.rec.send_columns(path, indexes=index,
                              columns=rr.Scalars.columns(scalars=values.ravel())
                              .partition(np.full(n, k)))

    # -- static ----------------------------------------------------------------------------
    def log_static(self) -> None:
        """The model, the series' names and colours, the plots' fixed lines; once per stream."""
        import rerun as rr

        robot.log_model(self.rec, self.geometry, self.tool)
        colors = scene.SERIES_COLORS
        series = {
            scene.WRENCH_MEASURED: scene.WRENCH_SERIES,
            scene.WRENCH_HAND: scene.WRENCH_SERIES,
            scene.TWIST: scene.TWIST_SERIES,
            scene.TIMING: scene.TIMING_SERIES,
            scene.DISPLACEMENT: scene.DISPLACEMENT_SERIES,
            scene.SELECTION: scene.SELECTION_SERIES,
            scene.JOINTS_RANGE: tuple(f"{j} [%]" for j in self.joint_names),
            scene.JOINTS_POSITION: tuple(f"{j} [deg]" for j in self.joint_names),
        }
        groups = scene.all_groups()
        self.rec.log(scene.GROUP, rr.StateConfiguration(
            values=[scene.group_name(a, r) for a, r in groups],
            colors=[scene.group_color(a, r) for a, r in groups]), static=True)
        for path, names in series.items():
            self.rec.log(path, rr.SeriesLines(names=list(names),
                                              colors=[colors[i % len(colors)]
                                                      for i in range(len(names))]),
                         static=True)

    # -- per block -------------------------------------------------------------------------
    def log(self, rows: Array) -> None:
        """Log a block of rows (N x C) on the ``time`` and ``tick`` timelines."""
        import rerun as rr

        rows = np.atleast_2d(np.asarray(rows, dtype=float))
        n = len(rows)
        if n == 0:
            return
        t = self._c(rows, "t")
        ticks = np.arange(self._ticks, self._ticks + n, dtype=np.int64)
        self._ticks += n
        index = [rr.TimeColumn(scene.TIME, duration=t), rr.TimeColumn(scene.TICK, sequence=ticks)]
        send = self.rec.send_columns

        raw = self._block(rows, [f"raw_{c}" for c in _W])
        hand = self._block(rows, [f"hand_{c}" for c in _W])
        self._scalars(scene.WRENCH_MEASURED, index, raw)
        self._scalars(scene.WRENCH_HAND, index, hand)

        axis = self._c(rows, "axis").astype(int)
        rotation = self._c(rows, "rotation").astype(int)
        colors = np.array([scene.group_color(a, r) for a, r in zip(axis, rotation, strict=True)],
                          dtype=np.uint8)
        self._scalars(scene.SELECTION, index, np.column_stack([axis, rotation]).astype(float))
        self._log_group_changes(t, ticks, axis, rotation)

        twist = self._block(rows, ["vx", "vy", "vz", "wx", "wy", "wz"])
        self._scalars(scene.TWIST, index, np.column_stack([twist[:, :3] * 1e3,
                                                           np.degrees(twist[:, 3:])]))
        self._scalars(scene.TIMING, index,
                      self._block(rows, ["tick_compute", "tick_period"]) * 1e6)

        q = self._block(rows, self._q_columns)
        mid = (self.limits.q_max + self.limits.q_min) / 2
        half = (self.limits.q_max - self.limits.q_min) / 2
        self._scalars(scene.JOINTS_RANGE, index, 100.0 * (q - mid) / half)
        self._scalars(scene.JOINTS_POSITION, index, np.degrees(q))

        # TCP and sensor frames; the sensor pose follows from the TCP's and the tool config.
        p_tcp = self._block(rows, ["tcp_x", "tcp_y", "tcp_z"])
        q_tcp = wxyz_to_xyzw(self._block(rows, ["tcp_qw", "tcp_qx", "tcp_qy", "tcp_qz"]))
        send(scene.TCP, indexes=index,
             columns=rr.Transform3D.columns(translation=p_tcp, quaternion=q_tcp))
        q_sensor = multiply_xyzw(q_tcp, self._q_tcp_sensor)
        p_sensor = p_tcp + rotate_xyzw(q_tcp, self._p_tcp_sensor)
        send(scene.SENSOR, indexes=index,
             columns=rr.Transform3D.columns(translation=p_sensor, quaternion=q_sensor))

        # Wrench arrows in the sensor frame: force and moment at the sensor origin.
        two = np.full(n, 2)
        for path, w, force_color in ((scene.WRENCH_MEASURED_ARROWS, raw, None),
                                     (scene.WRENCH_HAND_ARROWS, hand, colors)):
            vectors = np.stack([w[:, :3] * scene.FORCE_SCALE, w[:, 3:] * scene.TORQUE_SCALE],
                               axis=1).reshape(-1, 3)
            fc = (np.tile(np.array(scene.MEASURED_COLOR, dtype=np.uint8), (n, 1))
                  if force_color is None else force_color)
            arrow_colors = np.stack([fc, np.tile(np.array(scene.TORQUE_COLOR, dtype=np.uint8),
                                                 (n, 1))], axis=1).reshape(-1, 3)
            send(path, indexes=index,
                 columns=rr.Arrows3D.columns(vectors=vectors, colors=arrow_colors).partition(two))

        # Commanded twist at the TCP, base frame, coloured by the motion group.
        vectors = np.stack([twist[:, :3] * scene.LINEAR_SPEED_SCALE,
                            twist[:, 3:] * scene.ANGULAR_SPEED_SCALE], axis=1).reshape(-1, 3)
        origins = np.repeat(p_tcp, 2, axis=0)
        arrow_colors = np.stack([colors, np.tile(np.array(scene.TORQUE_COLOR, dtype=np.uint8),
                                                 (n, 1))], axis=1).reshape(-1, 3)
        send(scene.TWIST_ARROWS, indexes=index,
             columns=rr.Arrows3D.columns(vectors=vectors, origins=origins,
                                         colors=arrow_colors).partition(two))

        # Path: trace points (shown over the whole run by the blueprint), displacement, nominal.
        if self.p_start is None:
            self.p_start = p_tcp[0].copy()
        send(scene.TRACE, indexes=index,
             columns=rr.Points3D.columns(positions=p_tcp, colors=colors,
                                         radii=np.full(n, TRACE_RADIUS, dtype=np.float32)))
        self._scalars(scene.DISPLACEMENT, index, (p_tcp - self.p_start) * 1e3)
        self._log_nominal(t[-1], ticks[-1], p_tcp[-1])

        # Bodies, decimated.
        pick = self._link_rows(t)
        if len(pick):
            robot.log_body_poses(self.rec, t[pick], q[pick], self.kinematics, self.bodies,
                                 ticks=ticks[pick])
        self.rows_logged += n

    def _link_rows(self, t: Array) -> list[int]:
        pick = []
        for i, ti in enumerate(t):
            if ti >= self._next_link_time:
                pick.append(i)
                self._next_link_time = ti + self.link_period * 0.999
        return pick

    def _log_group_changes(self, t: Array, ticks: NDArray[np.int64], axis: NDArray[Any],
                           rotation: NDArray[Any]) -> None:
        import rerun as rr

        pairs = np.column_stack([axis, rotation])
        prev = np.vstack([pairs[:1] if self._last_group is None else [self._last_group],
                          pairs[:-1]])
        change = np.any(pairs != prev, axis=1)
        if self._last_group is None:
            change[0] = True
        self._last_group = (int(axis[-1]), int(rotation[-1]))
        idx = np.flatnonzero(change)
        if not len(idx):
            return
        names = [scene.group_name(int(axis[i]), int(rotation[i])) for i in idx]
        self.rec.send_columns(
            scene.GROUP,
            indexes=[rr.TimeColumn(scene.TIME, duration=t[idx]),
                     rr.TimeColumn(scene.TICK, sequence=ticks[idx])],
            columns=rr.StateChange.columns(state=names))

    def _log_nominal(self, t_last: float, tick_last: int, p_last: Array) -> None:
        """The nominal path: a straight line from the start along the axis moved most."""
        import rerun as rr

        assert self.p_start is not None
        d = p_last - self.p_start
        main = int(np.argmax(np.abs(d)))
        end = self.p_start.copy()
        end[main] += d[main]
        self.rec.set_time(scene.TIME, duration=float(t_last))
        self.rec.set_time(scene.TICK, sequence=int(tick_last))
        self.rec.log(scene.NOMINAL, rr.LineStrips3D([[self.p_start, end]],
                                                    colors=[scene.NOMINAL_RGBA],
                                                    radii=scene.NOMINAL_RADIUS,
                                                    labels=[f"nominal {'xyz'[main]}"]))
        self.rec.reset_time()
