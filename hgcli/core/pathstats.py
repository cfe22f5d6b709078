"""Quick statistics of a guided TCP path, for the run summary (numpy in, numpy out)."""

from __future__ import annotations

from typing import NamedTuple

import numpy as np
from numpy.typing import NDArray

from hgcli.core import patherror
from hgcli.core.spatial import quat_wxyz_to_matrix, rotation_angle

AXES = "xyz"


class PathSummary(NamedTuple):
    """Attributes:
    duration: [s]. path_length: travelled distance [m]. displacement: end - start [m].
    main_axis: the base axis of the largest displacement (0, 1, 2).
    max_cross_deviation: per base axis, max |p - p_start| on the axes other than the main one
        [m] (the main axis entry is 0).
    max_rotation: the largest orientation change from the start [rad].
    """

    duration: float
    path_length: float
    displacement: NDArray[np.float64]
    main_axis: int
    max_cross_deviation: NDArray[np.float64]
    max_rotation: float


def summarize(
    t: NDArray[np.float64],
    p: NDArray[np.float64],
    quat: NDArray[np.float64],
    main_axis: int | None = None,
) -> PathSummary:
    """Summarize positions ``p`` (N x 3, [m]) and quaternions (N x 4, w first) over time ``t``.

    ``main_axis`` forces the main axis (a simulation's true path is summarized along the main
    axis of the reported one, so the two cross-axis deviations are of the same axes); None:
    the axis of the largest displacement.
    """
    if len(t) == 0:
        return PathSummary(0.0, 0.0, np.zeros(3), main_axis or 0, np.zeros(3), 0.0)
    d = p - p[0]
    disp = d[-1]
    main = int(np.argmax(np.abs(disp))) if main_axis is None else main_axis
    cross = np.max(np.abs(d), axis=0)
    cross[main] = 0.0
    R0 = quat_wxyz_to_matrix(quat[0])
    step = max(1, len(t) // 2000)
    rot = max(rotation_angle(R0.T @ quat_wxyz_to_matrix(q)) for q in quat[::step])
    rot = max(rot, rotation_angle(R0.T @ quat_wxyz_to_matrix(quat[-1])))
    length = float(np.sum(np.linalg.norm(np.diff(p, axis=0), axis=1))) if len(p) > 1 else 0.0
    return PathSummary(float(t[-1] - t[0]), length, disp, main, cross, rot)


class MotionStats(NamedTuple):
    """Attributes:
    group_switches: changes of the active motion group over the run
        (:func:`hgcli.core.patherror.count_switches`, the one definition).
    peak_linear_acceleration: of the commanded TCP linear velocity [m/s^2].
    peak_angular_acceleration: [rad/s^2].
    peak_joint_speed_ratio: max over joints and time of |q_dot| / q_dot_max of the command.
    closest_limit: smallest distance of any commanded joint to its range limit [rad].
    closest_limit_joint: which joint (0-based).
    min_sigma: smallest singular value of the TCP Jacobian seen.
    """

    group_switches: int
    peak_linear_acceleration: float
    peak_angular_acceleration: float
    peak_joint_speed_ratio: float
    closest_limit: float
    closest_limit_joint: int
    min_sigma: float


def motion_stats(
    t: NDArray[np.float64],
    q_cmd: NDArray[np.float64],
    twist: NDArray[np.float64],
    axis: NDArray[np.float64],
    rotation: NDArray[np.float64],
    sigma: NDArray[np.float64],
    q_min: NDArray[np.float64],
    q_max: NDArray[np.float64],
    qdot_max: NDArray[np.float64],
) -> MotionStats:
    """Statistics of the commanded motion: switches, accelerations, limits, singularity."""
    if len(t) < 3:
        return MotionStats(0, 0.0, 0.0, 0.0, float("inf"), -1, float("inf"))
    dt = np.diff(t)
    dt[dt <= 0] = np.nan
    acc = np.diff(twist, axis=0) / dt[:, None]
    qdot = np.abs(np.diff(q_cmd, axis=0) / dt[:, None]) / qdot_max
    distance = np.minimum(q_cmd - q_min, q_max - q_cmd)
    k = np.unravel_index(np.argmin(distance), distance.shape)
    switches = patherror.group_switches(
        axis, rotation, twist[:, :3], twist[:, 3:], patherror.SegmentParams()
    )
    return MotionStats(
        switches,
        float(np.nanmax(np.linalg.norm(acc[:, :3], axis=1))),
        float(np.nanmax(np.linalg.norm(acc[:, 3:], axis=1))),
        float(np.nanmax(qdot)),
        float(distance[k]),
        int(k[1]),
        float(np.min(sigma)),
    )


# --- the same, over a run given in chunks of rows ------------------------------------------------


class PathAccumulator:
    """:func:`summarize` over a path given in consecutive chunks of rows, in bounded memory.

    Feed the chunks in order with :meth:`update`; then :meth:`rotation_rows` names the rows
    whose quaternions :func:`summarize` reads for the orientation change (one in ``N // 2000``,
    known once ``N`` is), and :meth:`result` with those quaternions returns what
    :func:`summarize` returns for the whole path, the same numbers to the last bit. It keeps
    the running extremes and one float a row (the step lengths, summed at the end as
    :func:`summarize` sums them).
    """

    def __init__(self) -> None:
        self.rows = 0
        self._t0 = self._t1 = 0.0
        self._p0 = self._p1 = np.zeros(3)
        self._q0 = self._q1 = np.array([1.0, 0.0, 0.0, 0.0])
        self._cross = np.zeros(3)
        self._steps: list[NDArray[np.float64]] = []

    def update(
        self, t: NDArray[np.float64], p: NDArray[np.float64], quat: NDArray[np.float64]
    ) -> None:
        """Add the next rows: times ``t`` (n), positions ``p`` (n x 3) [m], quaternions (n x 4)."""
        if len(t) == 0:
            return
        if self.rows == 0:
            self._t0, self._p0, self._q0 = float(t[0]), p[0].copy(), quat[0].copy()
            steps = p
        else:
            steps = np.vstack([self._p1, p])
        self._cross = np.maximum(self._cross, np.max(np.abs(p - self._p0), axis=0))
        if len(steps) > 1:
            self._steps.append(np.linalg.norm(np.diff(steps, axis=0), axis=1))
        self._t1, self._p1, self._q1 = float(t[-1]), p[-1].copy(), quat[-1].copy()
        self.rows += len(t)

    def rotation_rows(self) -> NDArray[np.int_]:
        """The rows (from 0) whose quaternions :meth:`result` needs: every ``N // 2000``-th."""
        return np.arange(0, self.rows, max(1, self.rows // 2000))

    def result(
        self, quats_at_rows: NDArray[np.float64] | None = None, main_axis: int | None = None
    ) -> PathSummary:
        """The :class:`PathSummary` of the rows so far.

        Args:
            quats_at_rows: the quaternions (K x 4) of the rows :meth:`rotation_rows` names.
            main_axis: as in :func:`summarize`.
        """
        if self.rows == 0:
            return PathSummary(0.0, 0.0, np.zeros(3), main_axis or 0, np.zeros(3), 0.0)
        if quats_at_rows is None or len(quats_at_rows) != len(self.rotation_rows()):
            raise ValueError("result() needs the quaternions of every row rotation_rows() names")
        disp = self._p1 - self._p0
        main = int(np.argmax(np.abs(disp))) if main_axis is None else main_axis
        cross = self._cross.copy()
        cross[main] = 0.0
        R0 = quat_wxyz_to_matrix(self._q0)
        rot = max(rotation_angle(R0.T @ quat_wxyz_to_matrix(q)) for q in quats_at_rows)
        rot = max(rot, rotation_angle(R0.T @ quat_wxyz_to_matrix(self._q1)))
        length = float(np.sum(np.concatenate(self._steps))) if self.rows > 1 else 0.0
        return PathSummary(self._t1 - self._t0, length, disp, main, cross, rot)


class MotionAccumulator:
    """:func:`motion_stats` over a run given in consecutive chunks of rows, in bounded memory.

    Keeps the last row of each chunk (for the differences across the boundary) and the running
    extremes; :meth:`result` equals :func:`motion_stats` of the whole run to the last bit.
    """

    def __init__(
        self, q_min: NDArray[np.float64], q_max: NDArray[np.float64], qdot_max: NDArray[np.float64]
    ) -> None:
        self.q_min, self.q_max, self.qdot_max = q_min, q_max, qdot_max
        self.rows = 0
        self._last: tuple[NDArray[np.float64], NDArray[np.float64], NDArray[np.float64]] | None
        self._last = None  # (t, q_cmd, twist) of the last row
        self._acc_lin = self._acc_ang = self._qdot = np.nan  # fmax: nan until a number
        self._closest = (np.inf, -1)  # (distance, joint), the first of the smallest
        self._min_sigma = np.inf
        self._switches = 0
        self._last_group: int | None = None  # the last active group code
        self._params = patherror.SegmentParams()

    def update(
        self,
        t: NDArray[np.float64],
        q_cmd: NDArray[np.float64],
        twist: NDArray[np.float64],
        axis: NDArray[np.float64],
        rotation: NDArray[np.float64],
        sigma: NDArray[np.float64],
    ) -> None:
        """Add the next rows (the arguments of :func:`motion_stats`, ``n`` rows each)."""
        n = len(t)
        if n == 0:
            return
        if self._last is not None:
            t_d = np.concatenate([self._last[0], t])
            q_d = np.vstack([self._last[1], q_cmd])
            w_d = np.vstack([self._last[2], twist])
        else:
            t_d, q_d, w_d = t, q_cmd, twist
        if len(t_d) > 1:
            dt = np.diff(t_d)
            dt[dt <= 0] = np.nan
            acc = np.diff(w_d, axis=0) / dt[:, None]
            qdot = np.abs(np.diff(q_d, axis=0) / dt[:, None]) / self.qdot_max
            self._acc_lin = np.fmax(
                self._acc_lin, np.fmax.reduce(np.linalg.norm(acc[:, :3], axis=1))
            )
            self._acc_ang = np.fmax(
                self._acc_ang, np.fmax.reduce(np.linalg.norm(acc[:, 3:], axis=1))
            )
            self._qdot = np.fmax(self._qdot, np.fmax.reduce(qdot, axis=None))
        distance = np.minimum(q_cmd - self.q_min, self.q_max - q_cmd)
        k = np.unravel_index(np.argmin(distance), distance.shape)
        best, value = self._closest[0], distance[k]
        # np.argmin of the whole run: the first nan, else the first of the smallest
        if not np.isnan(best) and (np.isnan(value) or value < best or self.rows == 0):
            self._closest = (float(value), int(k[1]))
        self._min_sigma = float(np.minimum(self._min_sigma, np.min(sigma)))
        codes = patherror.group_codes(
            axis, rotation, np.nan_to_num(twist[:, :3]), np.nan_to_num(twist[:, 3:]), self._params
        )
        active = codes[(codes != patherror.IDLE) & (codes != patherror.FREE)]
        if len(active):
            if self._last_group is not None:
                active = np.concatenate([[self._last_group], active])
            self._switches += int(np.count_nonzero(np.diff(active)))
            self._last_group = int(active[-1])
        self._last = (t[-1:].copy(), q_cmd[-1:].copy(), twist[-1:].copy())
        self.rows += n

    def result(self) -> MotionStats:
        """The :class:`MotionStats` of the rows so far."""
        if self.rows < 3:
            return MotionStats(0, 0.0, 0.0, 0.0, float("inf"), -1, float("inf"))
        return MotionStats(
            self._switches,
            float(self._acc_lin),
            float(self._acc_ang),
            float(self._qdot),
            self._closest[0],
            self._closest[1],
            self._min_sigma,
        )
