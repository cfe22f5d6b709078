"""The dead-band viscous law, eq. (18)-(19), and the rotation's inertia of eq. (13)."""

from __future__ import annotations

import numpy as np
from hypothesis import given
from hypothesis import strategies as st

from hgcli.core import controller
from hgcli.core.admittance import deadband_velocity, inertial_velocity
from hgcli.core.control_params import AdmittanceParams, Deadband

comp = st.floats(-100.0, 100.0, allow_nan=False)
vec3 = st.tuples(comp, comp, comp).map(np.array)


def test_eq18_by_hand() -> None:
    # f = (0, 13, 0) N, f_r = 3 N, b = 200 N s/m: v = (13 - 3) / 200 = 0.05 m/s along y.
    np.testing.assert_allclose(
        deadband_velocity(np.array([0.0, 13.0, 0.0]), 3.0, 200.0), [0.0, 0.05, 0.0]
    )
    # Oblique: |f| = 5 (3, 4, 0), f_r = 1, b = 2: v = f (5 - 1) / (2 * 5) = (1.2, 1.6, 0).
    np.testing.assert_allclose(
        deadband_velocity(np.array([3.0, 4.0, 0.0]), 1.0, 2.0), [1.2, 1.6, 0]
    )


def test_eq19_below_threshold_no_motion() -> None:
    np.testing.assert_array_equal(deadband_velocity(np.array([0.1, 0.2, 0.2]), 0.4, 2.0), 0.0)


@given(vec3, st.floats(0.0, 20.0), st.floats(0.1, 1000.0))
def test_properties(f, threshold, damping) -> None:
    v = deadband_velocity(f, threshold, damping)
    n = np.linalg.norm(f)
    if n <= threshold:
        np.testing.assert_array_equal(v, 0.0)
    else:
        # Parallel to the command, magnitude (|f| - f_r) / b.
        np.testing.assert_allclose(np.linalg.norm(v), (n - threshold) / damping, rtol=1e-9)
        np.testing.assert_allclose(np.cross(v, f), 0.0, atol=1e-9 * max(1.0, n * np.linalg.norm(v)))
        assert np.dot(v, f) > 0


def test_zero_command_zero_velocity() -> None:
    np.testing.assert_array_equal(deadband_velocity(np.zeros(3), 0.0, 1.0), 0.0)


def test_eq13_inertia_by_hand() -> None:
    # i = 0.2 kg m^2, beta = 2 N m s/rad: T = i / beta = 0.1 s. From rest towards eq. (16)'s
    # 0.5 rad/s about z, after 1 ms: 0.5 (1 - exp(-0.01)) = 0.0049750831 rad/s; after 0.1 s of
    # 1 ms steps (the target held) 0.5 (1 - exp(-1)) = 0.3160603 rad/s, the step response.
    target = np.array([0.0, 0.0, 0.5])
    w = inertial_velocity(target, np.zeros(3), 0.2, 2.0, 1e-3)
    np.testing.assert_allclose(w, [0.0, 0.0, 0.0049750831], rtol=1e-8)
    for _ in range(99):
        w = inertial_velocity(target, w, 0.2, 2.0, 1e-3)
    np.testing.assert_allclose(w, [0.0, 0.0, 0.31606028], rtol=1e-7)
    # Hands off at 0.5 rad/s: the tool coasts i / beta x 0.5 rad/s = 0.05 rad (2.9 deg) in all.
    w, turned = target.copy(), 0.0
    for _ in range(5000):
        w = inertial_velocity(np.zeros(3), w, 0.2, 2.0, 1e-3)
        turned += w[2] * 1e-3
    assert abs(turned - 0.05) < 0.0005, turned


def test_eq13_without_inertia_is_eq16() -> None:
    target, previous = np.array([0.1, -0.2, 0.3]), np.array([1.0, 1.0, 1.0])
    assert inertial_velocity(target, previous, 0.0, 2.0, 1e-3) is target


@given(vec3, vec3, st.floats(1e-4, 10.0), st.floats(0.1, 10.0), st.floats(1e-4, 1e-2))
def test_eq13_properties(target, previous, inertia, damping, dt) -> None:
    w = inertial_velocity(target, previous, inertia, damping, dt)
    # On the segment from the previous velocity to eq. (16)'s, at exp(-dt beta / i) of it from
    # the target: a first-order lag, never past the target, never reversing.
    a = np.exp(-dt * damping / inertia)
    np.testing.assert_allclose(w, target + a * (previous - target), atol=1e-9)
    gap = np.linalg.norm(target - previous)
    assert np.linalg.norm(w - target) <= gap * (1.0 + 1e-12) + 1e-12
    assert np.linalg.norm(w - previous) <= gap * (1.0 + 1e-12) + 1e-12


def test_the_admittance_lags_a_twist_by_the_inertia_and_not_a_push() -> None:
    """Stage 4 with the inertia: a twist's angular velocity starts at 1 - exp(-dt beta / i) of
    eq. (19)'s, the linear velocity of a push is eq. (18)'s at once. Negative control: no
    inertia, the angular velocity is eq. (19)'s at once."""
    params = AdmittanceParams(Deadband(3.0, 200.0), Deadband(0.4, 2.0), rotation_inertia=0.2)
    force, moment = np.array([0.0, 13.0, 0.0]), np.array([0.0, 0.0, 1.4])
    v, w = controller.admittance_twist(force, moment, np.zeros(6), params, 1e-3)
    np.testing.assert_allclose(v, [0.0, 0.05, 0.0])
    np.testing.assert_allclose(w, [0.0, 0.0, 0.5 * -np.expm1(-0.01)])
    plain = AdmittanceParams(Deadband(3.0, 200.0), Deadband(0.4, 2.0))
    np.testing.assert_allclose(controller.admittance_twist(force, moment, np.zeros(6), plain,
                                                           1e-3)[1], [0.0, 0.0, 0.5])
