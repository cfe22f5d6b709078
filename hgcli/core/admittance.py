"""The dead-band viscous admittance law, eq. (18)-(19).

A mass under Coulomb and viscous friction with its inertia neglected (eq. (14)-(17)): no motion
while the command is below the threshold, and beyond it a velocity along the command
proportional to the excess.
"""

from __future__ import annotations

import math

import numpy as np

from hgcli.core.spatial import Vec3, norm


def deadband_velocity(command: Vec3, threshold: float, damping: float) -> Vec3:
    """Eq. (18) (and eq. (19) with m, tau_r, beta in place of f, f_r, b).

    v = f (|f| - f_r) / (b |f|)  if |f| > f_r, else 0.

    Args:
        command: the force [N] (or moment [N·m]) command vector.
        threshold: the sensitivity threshold f_r [N] (or tau_r [N·m]), >= 0.
        damping: the motion constant b [N·s/m] (or beta [N·m·s/rad]), > 0.

    Returns:
        The velocity [m/s] (or angular velocity [rad/s]), parallel to ``command``.
    """
    n = norm(command)
    if n <= threshold or n == 0.0:
        return np.zeros(3)
    return command * ((n - threshold) / (damping * n))


def inertial_velocity(target: Vec3, previous: Vec3, inertia: float, damping: float,
                      dt: float) -> Vec3:
    """Eq. (13) with the inertia ``i`` kept: the velocity after ``dt`` of a body of inertia
    ``inertia`` [kg·m²] under the viscous friction ``damping`` (beta [N·m·s/rad]) whose velocity
    was ``previous`` and whose driving moment is that of eq. (16)'s velocity ``target``.

    i dw/dt = beta (target - w), ``target`` held over the period, solved exactly:
    w = target + (previous - target) exp(-dt beta / i). The velocity follows eq. (16)'s with
    the time constant i / beta; ``inertia`` 0 is eq. (16) itself (``target`` returned as is).
    Works the same on a force and the mass ``m`` of eq. (12).
    """
    if inertia <= 0.0:
        return target
    alpha = -math.expm1(-dt * damping / inertia)  # 1 - exp(-dt / T)
    return previous + alpha * (target - previous)
