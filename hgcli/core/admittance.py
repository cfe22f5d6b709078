"""The dead-band viscous admittance law, eq. (18)-(19).

A mass under Coulomb and viscous friction with its inertia neglected (eq. (14)-(17)): no motion
while the command is below the threshold, and beyond it a velocity along the command
proportional to the excess.
"""

from __future__ import annotations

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
