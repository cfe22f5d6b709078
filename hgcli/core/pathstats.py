"""Quick statistics of a guided TCP path, for the run summary (numpy in, numpy out)."""

from __future__ import annotations

from typing import NamedTuple

import numpy as np
from numpy.typing import NDArray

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


def summarize(t: NDArray[np.float64], p: NDArray[np.float64], quat: NDArray[np.float64]) -> PathSummary:
    """Summarize positions ``p`` (N x 3, [m]) and quaternions (N x 4, w first) over time ``t``."""
    if len(t) == 0:
        return PathSummary(0.0, 0.0, np.zeros(3), 0, np.zeros(3), 0.0)
    d = p - p[0]
    disp = d[-1]
    main = int(np.argmax(np.abs(disp)))
    cross = np.max(np.abs(d), axis=0)
    cross[main] = 0.0
    R0 = quat_wxyz_to_matrix(quat[0])
    step = max(1, len(t) // 2000)
    rot = max(rotation_angle(R0.T @ quat_wxyz_to_matrix(q)) for q in quat[::step])
    rot = max(rot, rotation_angle(R0.T @ quat_wxyz_to_matrix(quat[-1])))
    length = float(np.sum(np.linalg.norm(np.diff(p, axis=0), axis=1))) if len(p) > 1 else 0.0
    return PathSummary(float(t[-1] - t[0]), length, disp, main, cross, rot)
