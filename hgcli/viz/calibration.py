"""Calibration in the viewer: the pose set, the robot moving through it, the averaged wrench
at each pose and the fit residuals per pose (``hg calibrate``).

Per-pose data is on the ``pose`` sequence timeline (pose index), the motion between poses on
the ``time`` timeline. Usage::

    viz = open_calibration(options, run_dir, tool)      # None with --rerun off
    if viz: viz.pose_set(q_poses)                        # K x 7 [rad], before moving
    ...   viz.robot(t, q)                                # while moving (decimate yourself)
    ...   viz.sample(i, q_i, wrench_mean_i)              # after averaging at pose i
    if viz: viz.residuals(res_force, res_torque)         # K x 3 [N], K x 3 [N·m]
    if viz: viz.report(markdown_text); viz.close()
"""

from __future__ import annotations

from pathlib import Path
from typing import Any

import numpy as np
from numpy.typing import NDArray

from hgcli.config import ToolConfig
from hgcli.kinematics import Kinematics
from hgcli.viz import robot, scene
from hgcli.viz.frames import matrices_to_xyzw
from hgcli.viz.options import RerunOptions
from hgcli.viz.stream import VizStream, open_stream

Array = NDArray[np.float64]


class CalibrationViz:
    """Logs a calibration to an open stream.

    Args:
        stream: the open stream; closed by :meth:`close`.
        tool: the tool config (TCP and sensor frames, the centre of mass shown).
        model_path: the robot's MJCF; None: the shipped iiwa 7.
    """

    def __init__(self, stream: VizStream, tool: ToolConfig, model_path: Path | None = None) -> None:
        self.stream = stream
        self.rec = stream.rec
        self.tool = tool
        self.geometry = robot.with_tool(robot.read_geometry(model_path), tool)
        self.bodies = robot.body_names(self.geometry)
        self.kinematics = Kinematics(T_flange_tcp=tool.tcp.matrix(),
                                     T_flange_sensor=tool.sensor.matrix(), model_path=model_path)
        robot.log_model(self.rec, self.geometry, tool)
        import rerun as rr

        for path in (scene.WRENCH_MEASURED,):
            self.rec.log(path, rr.SeriesLines(names=list(scene.WRENCH_SERIES)), static=True)
        self.rec.log(scene.RESIDUALS_FORCE, rr.SeriesLines(names=["x [N]", "y [N]", "z [N]"]),
                     static=True)
        self.rec.log(scene.RESIDUALS_TORQUE,
                     rr.SeriesLines(names=["x [N·m]", "y [N·m]", "z [N·m]"]), static=True)

    def _log_frames(self, q: Array) -> None:
        """The TCP and sensor frames at ``q``, at the stream's current time."""
        import rerun as rr

        snap = self.kinematics.compute(q)
        for path, p, R in ((scene.TCP, snap.p_base_tcp, snap.R_base_tcp),
                           (scene.SENSOR, snap.p_base_sensor, snap.R_base_sensor)):
            quat = rr.Quaternion(xyzw=matrices_to_xyzw(R)[0])
            self.rec.log(path, rr.Transform3D(translation=p, quaternion=quat))

    def pose_set(self, q_poses: Array, labels: list[str] | None = None) -> None:
        """The planned poses: every TCP as a labelled point (static), the robot at pose i on
        the ``pose`` timeline."""
        import rerun as rr

        q_poses = np.atleast_2d(np.asarray(q_poses, dtype=float))
        labels = labels or [f"P{i + 1}" for i in range(len(q_poses))]
        tcp = np.array([self.kinematics.compute(q).p_base_tcp for q in q_poses])
        axis = np.array([self.kinematics.compute(q).R_base_tcp[:, 2] for q in q_poses])
        self.rec.log(scene.CALIBRATION_POSES,
                     rr.Points3D(tcp, radii=0.01, labels=labels, colors=[(255, 200, 0)]),
                     rr.Arrows3D(origins=tcp, vectors=axis * 0.06, colors=[(255, 200, 0)]),
                     static=True)
        robot.log_body_poses(self.rec, np.arange(len(q_poses)), q_poses, self.kinematics,
                             self.bodies, timeline=scene.POSE)

    def robot(self, t: float, q: Array) -> None:
        """The robot at time ``t`` [s] while it moves between poses."""
        q = np.asarray(q, dtype=float)
        robot.log_body_poses(self.rec, np.array([t]), q[None], self.kinematics, self.bodies)
        self.rec.set_time(scene.TIME, duration=t)
        self._log_frames(q)
        self.rec.reset_time()

    def sample(self, index: int, q: Array, wrench_in_sensor: Array) -> None:
        """The averaged wrench [N, N·m] (sensor frame) measured at pose ``index``."""
        import rerun as rr

        w = np.asarray(wrench_in_sensor, dtype=float)
        self.rec.set_time(scene.POSE, sequence=int(index))
        self._log_frames(np.asarray(q, dtype=float))
        self.rec.log(scene.WRENCH_MEASURED, rr.Scalars(w))
        self.rec.log(scene.WRENCH_MEASURED_ARROWS, rr.Arrows3D(
            vectors=[w[:3] * scene.FORCE_SCALE, w[3:] * scene.TORQUE_SCALE],
            colors=[scene.MEASURED_COLOR, scene.TORQUE_COLOR]))
        self.rec.reset_time()

    def residuals(self, force: Array, torque: Array) -> None:
        """Fit residuals per pose: measured minus model, force [N] and torque [N·m], K x 3."""
        import rerun as rr

        force, torque = np.atleast_2d(force), np.atleast_2d(torque)
        index = [rr.TimeColumn(scene.POSE, sequence=np.arange(len(force)))]
        for path, values in ((scene.RESIDUALS_FORCE, force), (scene.RESIDUALS_TORQUE, torque)):
            self.rec.send_columns(path, indexes=index, columns=rr.Scalars.columns(
                scalars=np.asarray(values, dtype=float).ravel()).partition(np.full(len(values), 3)))

    def report(self, markdown: str) -> None:
        """The fit result as text (static)."""
        import rerun as rr

        self.rec.log(scene.CALIBRATION_REPORT,
                     rr.TextDocument(markdown, media_type=rr.MediaType.MARKDOWN), static=True)

    def close(self) -> None:
        self.stream.close()


def open_calibration(options: RerunOptions, run_dir: Path, tool: ToolConfig,
                     name: str | None = None, model_path: Path | None = None) -> Any:
    """Open the stream with the calibration layout; None when the options say ``off``."""
    from hgcli.viz.blueprint import calibration_blueprint

    stream = open_stream(options, run_dir, recording_name=name,
                         blueprint=calibration_blueprint())
    if stream is None:
        return None
    return CalibrationViz(stream, tool, model_path)
