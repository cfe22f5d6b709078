"""Point-to-point joint trajectories (hgcli.core.trajectory): limits, ends, synchronization."""

from __future__ import annotations

import numpy as np
import pytest
from hypothesis import given
from hypothesis import strategies as st

from hgcli.core import trajectory

QDOT_MAX = np.array([1.71, 1.71, 1.75, 2.27, 2.44, 3.14, 3.14]) * 0.3
QDDOT_MAX = 1.0

joints = st.lists(st.floats(-2.5, 2.5), min_size=7, max_size=7).map(np.array)


def sampled(traj: trajectory.JointTrajectory, n: int = 400) -> list[trajectory.TrajectoryPoint]:
    return [traj.sample(t) for t in np.linspace(0.0, traj.duration, n)]


@pytest.mark.parametrize("profile", ["quintic", "trapezoid"])
@given(q0=joints, q1=joints)
def test_limits_ends_and_straight_line(profile, q0, q1) -> None:
    traj = trajectory.plan(q0, q1, QDOT_MAX, QDDOT_MAX, profile)
    points = sampled(traj)
    np.testing.assert_allclose(points[0].q, q0, atol=1e-12)
    np.testing.assert_allclose(points[-1].q, q1, atol=1e-12)
    np.testing.assert_allclose(points[0].qdot, 0.0, atol=1e-9)
    np.testing.assert_allclose(points[-1].qdot, 0.0, atol=1e-9)
    qdot = np.array([p.qdot for p in points])
    qddot = np.array([p.qddot for p in points])
    assert np.all(np.abs(qdot) <= QDOT_MAX * (1 + 1e-9) + 1e-12)
    assert np.all(np.abs(qddot) <= QDDOT_MAX * (1 + 1e-9) + 1e-12)
    # Every joint on the straight line between the ends (synchronized, no overshoot).
    dq = q1 - q0
    for p in points[::20]:
        s = np.dot(p.q - q0, dq) / max(np.dot(dq, dq), 1e-300)
        np.testing.assert_allclose(p.q, q0 + s * dq, atol=1e-9)
        assert -1e-9 <= s <= 1 + 1e-9


@pytest.mark.parametrize("profile", ["quintic", "trapezoid"])
def test_duration_is_the_shortest_within_the_limits(profile) -> None:
    q0 = np.zeros(7)
    q1 = np.array([1.0, -0.5, 0.2, 0.0, 0.0, 0.3, 2.0])
    traj = trajectory.plan(q0, q1, QDOT_MAX, QDDOT_MAX, profile)
    points = sampled(traj, 4001)
    peak_speed = np.max(np.abs([p.qdot for p in points]) / QDOT_MAX)
    peak_accel = np.max(np.abs([p.qddot for p in points]) / QDDOT_MAX)
    # Some joint reaches its speed or its acceleration limit: no slower than it must be.
    assert max(peak_speed, peak_accel) == pytest.approx(1.0, abs=1e-3)


def test_quintic_starts_and_stops_without_an_acceleration_step() -> None:
    traj = trajectory.plan(np.zeros(7), np.ones(7), QDOT_MAX, QDDOT_MAX)
    np.testing.assert_allclose(traj.sample(0.0).qddot, 0.0, atol=1e-12)
    np.testing.assert_allclose(traj.sample(traj.duration).qddot, 0.0, atol=1e-12)
    assert trajectory.plan(np.zeros(7), np.ones(7), QDOT_MAX, QDDOT_MAX,
                           "trapezoid").duration < traj.duration


def test_short_trapezoid_is_a_triangle_and_no_move_takes_no_time() -> None:
    traj = trajectory.plan(np.zeros(7), np.full(7, 0.01), QDOT_MAX, QDDOT_MAX, "trapezoid")
    mid = traj.sample(traj.duration / 2)
    assert np.max(np.abs(mid.qdot)) < QDOT_MAX.min()
    np.testing.assert_allclose(traj.sample(traj.duration / 2).q, np.full(7, 0.005), atol=1e-12)
    still = trajectory.plan(np.ones(7), np.ones(7), QDOT_MAX, QDDOT_MAX)
    assert still.duration == 0.0
    np.testing.assert_allclose(still.sample(1.0).q, np.ones(7))


def test_bad_limits_are_refused() -> None:
    with pytest.raises(ValueError, match="limits"):
        trajectory.plan(np.zeros(7), np.ones(7), 0.0, 1.0)
    with pytest.raises(ValueError, match="profile"):
        trajectory.plan(np.zeros(7), np.ones(7), 1.0, 1.0, "cubic")  # type: ignore[arg-type]
