"""From the end-effector twist to joint motion: eq. (21) and the limits around it.

The paper maps the twist through the pseudo-inverse of the Jacobian, q_dot = J^+ x_dot (eq. (21)),
and integrates it (its Fig. 4). Near a singularity the plain pseudo-inverse demands unbounded
joint speeds, so the inverse is damped (damped least squares) with a damping that is zero away
from singularities and grows as the smallest singular value falls below ``sigma_threshold``.
The result is then scaled uniformly (direction kept) to respect the joint speed limits and the
joint-range margins.
"""

from __future__ import annotations

from typing import NamedTuple

import numpy as np
from numpy.typing import NDArray

Array = NDArray[np.float64]


class JointVelocity(NamedTuple):
    """Result of :func:`damped_pseudo_inverse`.

    Attributes:
        qdot: joint velocities [rad/s].
        sigma_min: the smallest singular value of J (a distance to singularity).
        damping: the damping lambda used [same unit as sigma].
    """

    qdot: Array
    sigma_min: float
    damping: float
    nullspace: Array  # n x n projector onto the null space of J (I - J^+ J)


def adaptive_damping(sigma_min: float, sigma_threshold: float, max_damping: float) -> float:
    """lambda = max_damping sqrt(1 - (sigma_min / sigma_threshold)^2) below it, else 0."""
    if sigma_min >= sigma_threshold or sigma_threshold <= 0.0:
        return 0.0
    return max_damping * float(np.sqrt(1.0 - (sigma_min / sigma_threshold) ** 2))


def damped_pseudo_inverse(
    J: Array, twist: Array, sigma_threshold: float = 0.04, max_damping: float = 0.04
) -> JointVelocity:
    """Eq. (21), q_dot = J^+ x_dot, with singularity-adaptive damping.

    q_dot = V diag(s_i / (s_i^2 + lambda^2)) U^T x_dot; with lambda = 0 this is exactly the
    Moore-Penrose pseudo-inverse of eq. (21).

    Args:
        J: the 6 x n Jacobian (linear rows first, base frame, at the TCP).
        twist: the 6-vector [v; omega] [m/s, rad/s] (eq. (20)).
        sigma_threshold: below this smallest singular value, damping starts.
        max_damping: the damping at the singularity itself.
    """
    U, s, Vt = np.linalg.svd(J, full_matrices=False)
    sigma_min = float(s[-1])
    lam = adaptive_damping(sigma_min, sigma_threshold, max_damping)
    gains = s / (s * s + lam * lam)
    qdot = Vt.T @ (gains * (U.T @ twist))
    nullspace = np.eye(J.shape[1]) - Vt.T @ Vt
    return JointVelocity(qdot, sigma_min, lam, nullspace)


def nullspace_velocity(
    nullspace: Array,
    q: Array,
    q_rest: Array,
    gain: float,
    q_min: Array,
    q_max: Array,
    soft_margin: float,
) -> Array:
    """A joint velocity in the null space of J that leaves the TCP still [rad/s].

    It pulls the joints towards ``q_rest`` (the posture the operator left the arm in) with
    ``gain`` [1/s], and pushes every joint that is within ``soft_margin`` of a limit back towards
    the inside of its range, harder the closer it is.
    """
    pull = gain * (q_rest - q)
    to_max, to_min = q_max - q, q - q_min
    if min(to_max.min(), to_min.min()) >= soft_margin:
        return nullspace @ pull
    push = np.where(to_max < soft_margin, -(soft_margin - to_max), 0.0)
    push = push + np.where(to_min < soft_margin, soft_margin - to_min, 0.0)
    return nullspace @ (pull + 4.0 * gain * push)


def speed_scale(qdot: Array, qdot_max: Array) -> float:
    """The largest factor in (0, 1] with |factor * qdot_i| <= qdot_max_i for every joint."""
    peak = float(np.max(np.abs(qdot) / qdot_max))
    return 1.0 if peak <= 1.0 else 1.0 / peak


def limit_margin_scale(
    q: Array,
    qdot: Array,
    q_min: Array,
    q_max: Array,
    soft_margin: float,
    hard_margin: float,
) -> float:
    """A factor in [0, 1] that slows motion towards a joint limit: the haptic cue near limits.

    For every joint moving towards a limit within ``soft_margin`` [rad] of it, the factor falls
    linearly with the distance, to zero at ``hard_margin`` [rad]. The whole q_dot is scaled (the
    TCP keeps its direction), so the operator feels the damping rise; the joint approaches the
    hard margin exponentially and never crosses it. Motion away from a limit is not slowed.
    """
    span = max(soft_margin - hard_margin, 1e-9)
    distance = np.where(qdot > 0.0, q_max - q, q - q_min)
    towards = np.abs(qdot) > 1e-12
    if not towards.any():
        return 1.0
    return float(min(1.0, max(0.0, (float(distance[towards].min()) - hard_margin) / span)))


def singularity_scale(
    sigma: float, sigma_previous: float, sigma_slow: float, sigma_stop: float
) -> float:
    """A factor in [0, 1] that slows motion into a singularity, the way joint limits do.

    While the smallest singular value falls (sigma < sigma_previous) below ``sigma_slow``, the
    factor falls linearly to zero at ``sigma_stop``; motion that leaves the singularity is not
    slowed. Without it the damped inverse, at the edge of the workspace, trades the locked axes
    for the pushed one (the TCP sags instead of stopping).
    """
    if sigma >= sigma_previous or sigma >= sigma_slow:
        return 1.0
    return min(1.0, max(0.0, (sigma - sigma_stop) / max(sigma_slow - sigma_stop, 1e-12)))


def clamp_norm(v: Array, limit: float) -> Array:
    """``v`` scaled down to norm ``limit`` if it is longer."""
    n = float(np.sqrt(np.dot(v, v)))
    return v if n <= limit or n == 0.0 else v * (limit / n)


def rate_limit(target: Array, previous: Array, max_step: float) -> Array:
    """Move from ``previous`` towards ``target`` by at most ``max_step`` (Euclidean)."""
    return previous + clamp_norm(target - previous, max_step)
