"""The kinematic quantities the control law reads, computed elsewhere (``hgcli.kinematics``)."""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from numpy.typing import NDArray


@dataclass(frozen=True)
class KinematicsSnapshot:
    """Forward kinematics and Jacobian at one joint configuration, all in the base frame.

    Attributes:
        q: the joint positions [rad].
        p_base_tcp: TCP position [m].
        R_base_tcp: TCP orientation (the end-effector frame of the paper).
        p_base_sensor: sensor origin [m].
        R_base_sensor: sensor frame orientation, R_e^b of eq. (2).
        J_base_tcp: 6 x n Jacobian at the TCP point, rows [linear; angular], base frame.
    """

    q: NDArray[np.float64]
    p_base_tcp: NDArray[np.float64]
    R_base_tcp: NDArray[np.float64]
    p_base_sensor: NDArray[np.float64]
    R_base_sensor: NDArray[np.float64]
    J_base_tcp: NDArray[np.float64]
