"""The pure tool checks: the wrench at rest against noise and dead-band, and the motion no hand
causes (hgcli.core.toolcheck). Expected values are built from the inputs by hand."""

from __future__ import annotations

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from hgcli.core.toolcheck import G, SlidingMoments, UnattendedMotion, check_at_rest

DOWN = np.array([0.0, 0.0, -1.0])


def at_rest(offset: np.ndarray, noise: float = 0.05, n: int = 200, seed: int = 0) -> np.ndarray:
    rng = np.random.default_rng(seed)
    noise_scale = np.r_[noise, noise, noise, noise / 20, noise / 20, noise / 20]
    return offset + rng.normal(0.0, 1.0, (n, 6)) * noise_scale


@given(st.integers(0, 10_000), st.floats(0.0, 0.3))
@settings(max_examples=50, deadline=None)
def test_noise_alone_is_ok(seed: int, noise: float) -> None:
    check = check_at_rest(at_rest(np.zeros(6), noise, seed=seed), 3.0, 0.4, DOWN)
    assert check.ok and check.reason == ""


def test_a_heavier_tool_is_named_as_a_mass() -> None:
    # 1.8 kg more than the file: the hand wrench is its weight, along gravity
    extra = np.r_[1.8 * G * DOWN, 0.0, 0.0, 0.0]
    check = check_at_rest(at_rest(extra), 3.0, 0.4, DOWN)
    assert not check.ok
    assert check.mass_error_kg == pytest.approx(1.8, abs=0.02)
    assert "1.80 kg heavier" in check.reason and "hg calibrate" in check.reason
    assert "--bias-only" not in check.reason


def test_a_bias_across_gravity_says_bias_only() -> None:
    check = check_at_rest(at_rest(np.r_[2.6, 0.0, 0.0, 0.0, 0.0, 0.0]), 3.0, 0.4, DOWN)
    assert not check.ok and "hg calibrate --bias-only" in check.reason
    # the limit is 0.8 of the dead-band, above 6 sigma of the noise
    assert check.force_limit_N == pytest.approx(2.4)
    below = check_at_rest(at_rest(np.r_[2.2, 0.0, 0.0, 0.0, 0.0, 0.0]), 3.0, 0.4, DOWN)
    assert below.ok


def test_a_torque_bias_is_refused() -> None:
    check = check_at_rest(at_rest(np.r_[0.0, 0.0, 0.0, 0.0, 0.35, 0.0]), 3.0, 0.4, DOWN)
    assert not check.ok and check.torque_Nm == pytest.approx(0.35, abs=0.01)


def test_noisy_sources_get_a_wider_limit() -> None:
    # noise 1 N per axis: 6 sigma of sqrt(3) N is above the dead-band's 0.8
    check = check_at_rest(at_rest(np.r_[5.0, 0, 0, 0, 0, 0], noise=1.0), 3.0, 0.4, DOWN)
    assert check.force_limit_N == pytest.approx(6 * np.sqrt(3.0), rel=0.15)
    assert check.ok


def steady_motion(
    monitor: UnattendedMotion,
    force: np.ndarray,
    speed: float,
    ticks: int,
    dt: float = 1e-3,
    seed: int = 0,
    tremor: float = 0.0,
) -> int | None:
    """Feed a moving tool; the tick the monitor tripped at, or None."""
    rng = np.random.default_rng(seed)
    for k in range(ticks):
        t = k * dt
        f = force + rng.normal(0.0, 0.05, 3) + tremor * np.sin(2 * np.pi * 10.0 * t) * np.ones(3)
        if monitor.update(f, np.array([0.0, 0.0, -speed * t])):
            return k
    return None


def test_a_steady_wrench_that_moves_the_tool_trips_at_the_distance() -> None:
    m = UnattendedMotion(max_distance=0.05, window=300, min_std=0.15)
    k = steady_motion(m, np.array([0.0, 0.0, -15.0]), speed=0.06, ticks=2000)
    assert k is not None
    moved = 0.06 * k * 1e-3
    assert 0.05 < moved <= 0.05 + 0.06 * 1e-3 + 1e-9  # the first tick beyond 50 mm
    assert "unattended motion" in (m.reason or "") and "hg calibrate" in (m.reason or "")


def test_a_hand_with_tremor_never_trips() -> None:
    m = UnattendedMotion(max_distance=0.05, window=300, min_std=0.15)
    assert steady_motion(m, np.array([0.0, 0.0, -15.0]), 0.06, 2000, tremor=0.5) is None


def test_switched_off_by_a_zero_std_never_trips() -> None:
    # negative control: without the variability condition a steady wrench is taken for a hand
    m = UnattendedMotion(max_distance=0.05, window=300, min_std=0.0)
    assert steady_motion(m, np.array([0.0, 0.0, -15.0]), 0.06, 2000) is None


def test_a_force_there_from_the_start_never_passes_for_a_hand() -> None:
    # The uncompensated weight of a wrong tool: 17.6 N from the first tick, shaking by newtons
    # as the tool sinks. A hand's push starts from nothing: until the force has been below the
    # dead-band once, no variability moves the anchor. Negative control: without the rule
    # the shaking re-anchors the monitor and it never trips.
    def sink(monitor: UnattendedMotion) -> float | None:
        rng = np.random.default_rng(0)
        for k in range(3000):
            z = -0.02 * k * 1e-3
            force = np.array([0.0, 0.0, -17.6]) + rng.normal(0.0, 1.5, 3)
            if monitor.update(force, np.array([0.0, 0.0, z])):
                return -z
        return None

    moved = sink(UnattendedMotion(max_distance=0.02, window=300, min_std=0.15, rest_force=3.0))
    assert moved is not None and 0.02 < moved <= 0.02 + 0.02e-3 + 1e-12
    assert sink(UnattendedMotion(max_distance=0.02, window=300, min_std=0.15)) is None


def test_a_hand_that_takes_hold_of_a_tool_at_rest_moves_the_anchor() -> None:
    m = UnattendedMotion(max_distance=0.05, window=300, min_std=0.15, rest_force=3.0)
    m.update(np.zeros(3), np.zeros(3))  # hands off first
    assert steady_motion(m, np.array([0.0, 0.0, -15.0]), 0.06, 2000, tremor=0.5) is None


@settings(max_examples=60, deadline=None)
@given(
    window=st.integers(1, 40),
    values=st.lists(
        st.lists(st.floats(-200.0, 200.0, allow_nan=False), min_size=3, max_size=3),
        min_size=1,
        max_size=150,
    ),
)
def test_sliding_moments_are_the_windows_mean_and_std(
    window: int, values: list[list[float]]
) -> None:
    m = SlidingMoments(window, 3)
    for k, v in enumerate(values):
        m.push(np.array(v))
        last = np.array(values[max(0, k + 1 - window) : k + 1])
        assert m.full == (k + 1 >= window)
        np.testing.assert_allclose(m.mean(), last.mean(axis=0), rtol=0.0, atol=1e-9)
        # the variance to the rounding of sums of squares of up to 200 N (the std's square
        # root would magnify a 1e-11 rounding of a zero variance to 3e-6)
        np.testing.assert_allclose(m.std() ** 2, last.var(axis=0), rtol=0.0, atol=1e-8)


def test_sliding_moments_forget_what_left_the_window() -> None:
    # Negative control: a window that kept the oldest value (the sums never decremented) would
    # report the 100 N outlier's spread long after it left.
    m = SlidingMoments(10, 3)
    m.push(np.array([100.0, 0.0, 0.0]))
    for _ in range(10):
        m.push(np.array([1.0, 2.0, 3.0]))
    np.testing.assert_array_equal(m.std(), np.zeros(3))
    np.testing.assert_allclose(m.mean(), [1.0, 2.0, 3.0], rtol=0.0, atol=1e-12)
    assert not np.allclose(np.std([[100.0, 0, 0]] + [[1.0, 2, 3]] * 10, axis=0), 0.0)
