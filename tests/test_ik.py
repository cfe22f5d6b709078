"""Eq. (21) with damping, and the limits around it."""

from __future__ import annotations

import numpy as np
from hypothesis import given
from hypothesis import strategies as st

from hgcli.core import ik
from hgcli.kinematics import Kinematics

QDOT_MAX = np.deg2rad([98, 98, 100, 130, 140, 180, 180])


def test_undamped_is_the_pseudo_inverse() -> None:
    kin = Kinematics()
    q = np.deg2rad([10, 30, -20, -90, 15, 60, 5])
    _, J = kin.flange(q)
    twist = np.array([0.01, -0.02, 0.03, 0.1, -0.2, 0.05])
    sol = ik.damped_pseudo_inverse(J, twist, sigma_threshold=0.0)
    np.testing.assert_allclose(sol.qdot, np.linalg.pinv(J) @ twist, atol=1e-12)
    np.testing.assert_allclose(J @ sol.qdot, twist, atol=1e-12)
    assert sol.damping == 0.0


def test_damping_grows_near_singularity() -> None:
    kin = Kinematics()
    _, J = kin.flange(np.zeros(7))  # stretched straight up: singular
    sol = ik.damped_pseudo_inverse(J, np.array([0.1, 0, 0, 0, 0, 0.0]))
    assert sol.sigma_min < 1e-9
    assert sol.damping > 0.0
    assert np.all(np.isfinite(sol.qdot))


@given(st.lists(st.floats(-100.0, 100.0), min_size=7, max_size=7))
def test_speed_scale_respects_limits(values) -> None:
    qdot = np.array(values)
    s = ik.speed_scale(qdot, QDOT_MAX)
    assert 0.0 < s <= 1.0
    assert np.all(np.abs(qdot * s) <= QDOT_MAX * (1 + 1e-12))


@given(st.floats(-2.0, 2.0), st.floats(-3.0, 3.0))
def test_limit_margin_never_crosses(q0, qdot0) -> None:
    q_min, q_max = np.full(7, -2.0), np.full(7, 2.0)
    q = np.full(7, q0)
    qdot = np.full(7, qdot0)
    hard = np.deg2rad(2.0)
    s = ik.limit_margin_scale(q, qdot, q_min, q_max, np.deg2rad(10.0), hard)
    assert 0.0 <= s <= 1.0
    # Within the hard margin, motion towards the limit is stopped.
    if qdot0 > 1e-12 and q_max[0] - q0 <= hard:
        assert s == 0.0
    if qdot0 < -1e-12 and q0 - q_min[0] <= hard:
        assert s == 0.0


def test_rate_limit_and_clamp() -> None:
    np.testing.assert_allclose(ik.clamp_norm(np.array([3.0, 4.0, 0.0]), 1.0), [0.6, 0.8, 0.0])
    np.testing.assert_allclose(ik.rate_limit(np.array([1.0, 0, 0]), np.zeros(3), 0.1), [0.1, 0, 0])
