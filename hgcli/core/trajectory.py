"""Smooth point-to-point joint trajectories within joint speed and acceleration limits.

All joints follow one normalized time scaling s(t) from 0 to 1, q(t) = q0 + s(t) (q1 - q0), so
they start and arrive together and the path is the straight line in joint space. Two scalings:

- ``quintic``: s = 10 u^3 - 15 u^4 + 6 u^5, u = t / T; zero speed and acceleration at both ends
  (no jerk step at the start or the stop). Peak speed 15/8 |dq| / T, peak acceleration
  10 / sqrt(3) |dq| / T^2.
- ``trapezoid``: constant acceleration, cruise, constant deceleration (a triangle when the move is
  too short to reach cruise speed); the shortest move within the limits.

The duration T is the shortest for which every joint stays within its limits.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Literal, NamedTuple

import numpy as np
from numpy.typing import NDArray

Array = NDArray[np.float64]
Profile = Literal["quintic", "trapezoid"]

QUINTIC_PEAK_SPEED = 15.0 / 8.0  # max ds/du
QUINTIC_PEAK_ACCELERATION = 10.0 / np.sqrt(3.0)  # max |d2s/du2|


class TrajectoryPoint(NamedTuple):
    """Joint positions [rad], speeds [rad/s] and accelerations [rad/s^2] at one instant."""

    q: Array
    qdot: Array
    qddot: Array


@dataclass(frozen=True)
class JointTrajectory:
    """A point-to-point joint move (see :func:`plan`).

    Attributes:
        q_start, q_end: joint positions at t = 0 and t = duration [rad].
        duration: T [s].
        profile: the time scaling.
        peak_speed: for ``trapezoid``, the cruise value of ds/dt [1/s]; for ``quintic``, unused.
    """

    q_start: Array
    q_end: Array
    duration: float
    profile: Profile = "quintic"
    peak_speed: float = 0.0

    def scaling(self, t: float) -> tuple[float, float, float]:
        """s, ds/dt [1/s], d2s/dt2 [1/s^2] at time ``t`` [s] (clamped to [0, T])."""
        T = self.duration
        if T <= 0.0:
            return 1.0, 0.0, 0.0
        t = min(max(t, 0.0), T)
        if self.profile == "quintic":
            u = t / T
            s = u**3 * (10.0 - 15.0 * u + 6.0 * u * u)
            ds = 30.0 * u**2 * (1.0 - u) ** 2 / T
            dds = 60.0 * u * (1.0 - u) * (1.0 - 2.0 * u) / T**2
            return s, ds, dds
        v = self.peak_speed
        ta = T - 1.0 / v  # acceleration time: T = 1/v + v/a with ta = v/a
        a = v / ta
        if t < ta:
            return 0.5 * a * t * t, a * t, a
        if t <= T - ta:
            return 0.5 * a * ta * ta + v * (t - ta), v, 0.0
        r = T - t
        return 1.0 - 0.5 * a * r * r, a * r, -a

    def sample(self, t: float) -> TrajectoryPoint:
        """Joint positions, speeds and accelerations at time ``t`` [s]."""
        s, ds, dds = self.scaling(t)
        dq = self.q_end - self.q_start
        return TrajectoryPoint(self.q_start + s * dq, ds * dq, dds * dq)


def plan(
    q_start: Array,
    q_end: Array,
    qdot_max: Array | float,
    qddot_max: Array | float,
    profile: Profile = "quintic",
) -> JointTrajectory:
    """The shortest synchronized move from ``q_start`` to ``q_end`` within the limits.

    Args:
        q_start, q_end: joint positions [rad].
        qdot_max: joint speed limits [rad/s], > 0 (scalar or per joint).
        qddot_max: joint acceleration limits [rad/s^2], > 0 (scalar or per joint).
        profile: ``quintic`` or ``trapezoid``.
    """
    q0 = np.asarray(q_start, dtype=float)
    q1 = np.asarray(q_end, dtype=float)
    dq = np.abs(q1 - q0)
    vmax = np.broadcast_to(np.asarray(qdot_max, dtype=float), dq.shape)
    amax = np.broadcast_to(np.asarray(qddot_max, dtype=float), dq.shape)
    if np.any(vmax <= 0.0) or np.any(amax <= 0.0):
        raise ValueError("speed and acceleration limits must be > 0")
    moving = dq > 1e-12  # [rad]; below that a joint does not move
    if not np.any(moving):
        return JointTrajectory(q0.copy(), q1.copy(), 0.0, profile)
    # Limits on the normalized scaling s: ds/dt <= V, d2s/dt2 <= A for every joint.
    V = float(np.min(vmax[moving] / dq[moving]))
    A = float(np.min(amax[moving] / dq[moving]))
    if profile == "quintic":
        T = max(QUINTIC_PEAK_SPEED / V, np.sqrt(QUINTIC_PEAK_ACCELERATION / A))
        return JointTrajectory(q0.copy(), q1.copy(), float(T), profile)
    if profile != "trapezoid":
        raise ValueError(f"unknown profile {profile!r}; use quintic or trapezoid")
    v = min(V, float(np.sqrt(A)))  # a triangle when the cruise speed is not reached
    return JointTrajectory(q0.copy(), q1.copy(), 1.0 / v + v / A, profile, v)
