"""The link-side estimate of a motor-sensing arm: eq. (E1) and the low-passes of its torques,
first-order and second-order Butterworth (eq. (E2)), by hand and by their invariants."""

from __future__ import annotations

import math

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from hgcli import session
from hgcli.core import elasticity
from hgcli.plugin_api import RobotState

DT = 1e-3


def _state(q: np.ndarray, tau: np.ndarray) -> RobotState:
    return RobotState(time=0.0, q=q, tau_measured=tau, tau_external=np.zeros_like(tau))


def _filtered(kind: str, cutoff: float, u: np.ndarray) -> np.ndarray:
    """The estimate's deflection term, tau / K with K = 1 and q = 0, over the inputs ``u``."""
    link = session.LinkSideJoints(np.ones(1), cutoff, DT, kind)  # type: ignore[arg-type]
    return np.array([link(_state(np.zeros(1), np.array([x])))[0] for x in u])


def _amplitude(kind: str, cutoff: float, hz: float) -> float:
    """The steady amplitude of the response to a unit sine of ``hz``."""
    t = np.arange(int(6.0 / DT)) * DT
    y = _filtered(kind, cutoff, np.sin(2 * np.pi * hz * t))
    return float(np.abs(y[len(y) // 2 :]).max())


def test_the_link_side_is_the_motor_side_plus_the_transmissions_wind_up() -> None:
    """Eq. (E1) by hand: 30 N m on a 10^4 N m/rad joint is 3 mrad."""
    q = elasticity.link_positions(
        np.array([0.5, -1.0]), np.array([30.0, -5.0]), np.array([1e4, 5e3])
    )
    np.testing.assert_allclose(q, [0.503, -1.001], rtol=0, atol=1e-15)


def test_the_butterworth_period_is_the_exponential_of_its_matrix() -> None:
    """Eq. (E2)'s Phi against e^{A dt} summed as a series, for cutoffs from 0.5 to 20 Hz."""
    for cutoff in (0.5, 2.0, 3.0, 20.0):
        w = 2 * np.pi * cutoff
        a = np.array([[0.0, 1.0], [-w * w, -math.sqrt(2.0) * w]]) * DT
        phi, term = np.eye(2), np.eye(2)
        for k in range(1, 30):
            term = term @ a / k
            phi = phi + term
        np.testing.assert_allclose(
            np.reshape(elasticity.butterworth_coefficients(cutoff, DT), (2, 2)),
            phi,
            rtol=1e-12,
            atol=1e-12,
        )


def test_a_butterworth_passes_half_the_power_at_its_cutoff_and_little_beyond() -> None:
    """By hand: |H| = 1 / sqrt(1 + (f / fc)^4), 0.707 at the cutoff; at 5.3 Hz (the arm's mode
    stretched out) from 3 Hz 0.305, against 0.353 from the first-order 2 Hz, and falling at
    40 dB per decade (10x the frequency: 1/100) where the first-order falls at 20."""
    assert _amplitude("butterworth", 3.0, 3.0) == pytest.approx(1 / math.sqrt(2), rel=0.01)
    assert _amplitude("butterworth", 3.0, 5.3) == pytest.approx(
        1 / math.sqrt(1 + (5.3 / 3) ** 4), rel=0.01
    )
    assert _amplitude("first-order", 2.0, 5.3) == pytest.approx(
        1 / math.sqrt(1 + (5.3 / 2) ** 2), rel=0.01
    )
    assert _amplitude("butterworth", 3.0, 30.0) < 0.011
    assert _amplitude("first-order", 3.0, 30.0) > 0.09  # negative control: one pole


def test_the_estimate_starts_where_the_robot_is() -> None:
    """No start-up jump: the first estimate is eq. (E1) at the first reading, unfiltered, and a
    steady reading stays there (both filters)."""
    q, tau, k = np.array([0.1, -0.7]), np.array([12.0, -3.0]), np.array([1e4, 8e3])
    for kind in ("first-order", "butterworth"):
        link = session.LinkSideJoints(k, 3.0, DT, kind)  # type: ignore[arg-type]
        for _ in range(500):
            np.testing.assert_allclose(
                link(_state(q, tau)), elasticity.link_positions(q, tau, k), rtol=0, atol=1e-15
            )


def test_a_torque_step_settles_with_the_butterworths_overshoot() -> None:
    """A step of the torque: the estimate follows it within 1 % after 0.25 s (3 Hz), overshoots
    by the Butterworth's e^{-pi} = 4.3 %, and the first-order never overshoots."""
    u = np.concatenate([np.zeros(1), np.ones(2000)])
    y = _filtered("butterworth", 3.0, u)
    assert abs(y[-1] - 1.0) < 1e-9
    assert abs(y[int(0.25 / DT)] - 1.0) < 0.01 + math.exp(-math.pi)
    assert y.max() == pytest.approx(1 + math.exp(-math.pi), rel=0.002)
    assert _filtered("first-order", 3.0, u).max() <= 1.0


@settings(max_examples=50, deadline=None)
@given(
    st.lists(st.floats(-50.0, 50.0), min_size=2, max_size=200),
    st.lists(st.floats(-50.0, 50.0), min_size=2, max_size=200),
    st.floats(-3.0, 3.0),
    st.floats(0.5, 20.0),
)
def test_the_butterworth_is_linear_and_unbiased(
    xs: list[float], ys: list[float], a: float, cutoff: float
) -> None:
    """Linear in its input from a common start, and a constant input from rest is kept exactly."""
    n = min(len(xs), len(ys))
    x, y = np.array(xs[:n]), np.array(ys[:n])
    y[0] = x[0]  # the same first reading: the filters start from the same state
    fx, fy = _filtered("butterworth", cutoff, x), _filtered("butterworth", cutoff, y)
    combined = _filtered("butterworth", cutoff, a * x + (1 - a) * y)
    np.testing.assert_allclose(
        combined, a * fx + (1 - a) * fy, rtol=0, atol=1e-9 * (1 + abs(a)) * 50
    )
    steady = _filtered("butterworth", cutoff, np.full(n, x[0]))
    np.testing.assert_allclose(steady, x[0], rtol=0, atol=1e-12 * max(1.0, abs(x[0])))


@settings(max_examples=30, deadline=None)
@given(st.integers(0, 2**32 - 1), st.floats(0.5, 20.0), st.integers(1, 7))
def test_the_loops_estimate_is_the_pure_equations_bit_for_bit(
    seed: int, cutoff: float, joints: int
) -> None:
    """What the loop runs each tick (floats, joint by joint) is eq. (E2) then (E1) as
    :mod:`hgcli.core.elasticity` writes them (numpy), to the last bit."""
    rng = np.random.default_rng(seed)
    k = rng.uniform(1e3, 5e4, joints)
    link = session.LinkSideJoints(k, cutoff, DT, "butterworth")
    phi = elasticity.butterworth_coefficients(cutoff, DT)
    tau = rate = None
    for _ in range(300):
        q, u = rng.normal(size=joints), rng.normal(scale=30.0, size=joints)
        got = link(_state(q, u))
        if tau is None:
            tau, rate = u.copy(), np.zeros(joints)
        tau, rate = elasticity.butterworth_step(tau, rate, u, phi)
        assert np.array_equal(got, elasticity.link_positions(q, tau, k))
