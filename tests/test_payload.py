"""Payload identification (hgcli.core.payload): the regressor, the weighted least squares, the
identifiability of pose sets, the joint-space model and the bias-only re-estimate."""

from __future__ import annotations

import numpy as np
import pytest
from hypothesis import given
from hypothesis import strategies as st

from hgcli.core import compensation, payload
from hgcli.core.compensation import STANDARD_GRAVITY, ToolParameters
from hgcli.core.spatial import Wrench, exp_so3, rpy_to_matrix

MASS, COM = 1.7, np.array([0.03, -0.05, 0.09])
F0, T0 = np.array([1.2, -0.7, 2.5]), np.array([0.04, -0.02, 0.03])


def random_rotations(n: int, rng: np.random.Generator) -> np.ndarray:
    return np.array([exp_so3(rng.normal(size=3) * 2.0) for _ in range(n)])


def gravity_in(R: np.ndarray) -> np.ndarray:
    return np.einsum("nji,j->ni", R, STANDARD_GRAVITY)


def readings(g: np.ndarray, rng: np.random.Generator | None = None,
             sigma: tuple[float, float] = (0.0, 0.0)) -> np.ndarray:
    w = payload.tool_wrench_in_sensor(g, MASS, COM, F0, T0)
    if rng is not None:
        w = w + rng.normal(size=w.shape) * np.repeat(sigma, 3)
    return w


def test_regressor_matches_the_compensation_model() -> None:
    # The regressor times phi is the wrench compensation.py subtracts, plus the bias.
    rng = np.random.default_rng(1)
    tool = ToolParameters(MASS, COM, F0, T0)
    phi = np.concatenate([[MASS], MASS * COM, F0, T0])
    for R in random_rotations(20, rng):
        model = compensation.tool_gravity_wrench_in_sensor(R, tool)
        expected = np.concatenate([model.force + F0, model.torque + T0])
        np.testing.assert_allclose(payload.wrench_regressor(R.T @ STANDARD_GRAVITY) @ phi,
                                   expected, atol=1e-12)


def test_noise_free_fit_is_exact_and_compensates_to_zero_in_any_pose() -> None:
    rng = np.random.default_rng(2)
    g = gravity_in(random_rotations(10, rng))
    est = payload.identify_wrench_model(g, readings(g), sigma=[0.05] * 3 + [0.002] * 3)
    assert est.rank == 10
    assert est.mass == pytest.approx(MASS, abs=1e-9)
    np.testing.assert_allclose(est.com_in_sensor, COM, atol=1e-9)
    np.testing.assert_allclose(est.force_bias, F0, atol=1e-9)
    np.testing.assert_allclose(est.torque_bias, T0, atol=1e-9)
    # The sign test: with the identified tool, the compensated hand wrench is zero in poses
    # the fit never saw.
    tool = ToolParameters(est.mass, est.com_in_sensor, est.force_bias, est.torque_bias)
    for R in random_rotations(50, rng):
        raw = payload.tool_wrench_in_sensor(R.T @ STANDARD_GRAVITY, MASS, COM, F0, T0)[0]
        hand = compensation.hand_wrench_in_sensor(Wrench(raw[:3], raw[3:]), R, tool)
        np.testing.assert_allclose(hand.as_array(), 0.0, atol=1e-8)


def test_wrong_sign_convention_fits_a_negative_mass() -> None:
    # Readings of the opposite convention (sensor on tool) give m < 0: what the caller refuses.
    rng = np.random.default_rng(3)
    g = gravity_in(random_rotations(8, rng))
    est = payload.identify_wrench_model(g, -readings(g), sigma=[0.05] * 3 + [0.002] * 3)
    assert est.mass == pytest.approx(-MASS)


def test_accuracy_follows_the_rule_of_thumb_and_the_reported_uncertainty() -> None:
    # Monte Carlo: 12 spread poses, averaged noise 0.03 N and 1.5 mN·m (docs/calibration.md).
    rng = np.random.default_rng(4)
    g = gravity_in(random_rotations(12, rng))
    sigma = (0.03, 0.0015)
    masses, coms, reported = [], [], []
    for _ in range(400):
        est = payload.identify_wrench_model(g, readings(g, rng, sigma), np.repeat(sigma, 3))
        masses.append(est.mass)
        coms.append(est.com_in_sensor)
        reported.append(est.mass_std)
    spread_m = np.std(masses)
    # Rule of thumb: delta m ~ sigma_F / (g sqrt(N)) (order of magnitude).
    assert 0.3 < spread_m / (0.03 / (9.81 * np.sqrt(12))) < 3.0
    # The reported one-sigma uncertainty matches the actual spread (within 20 %).
    assert np.median(reported) == pytest.approx(spread_m, rel=0.2)
    # Centre of mass to a fraction of a millimetre.
    assert np.max(np.std(coms, axis=0)) < 0.3e-3
    assert np.abs(np.mean(masses) - MASS) < 3 * spread_m / np.sqrt(400) + 1e-6


@pytest.mark.parametrize(("directions", "rank"), [(1, 6), (2, 9), (3, 10)])
def test_rank_grows_with_distinct_gravity_directions(directions: int, rank: int) -> None:
    # Rolling about the gravity direction does not change g_s: only distinct g_s count.
    base = [np.array([0.0, 0.0, 9.81]), np.array([9.81, 0.0, 0.0]), np.array([0.0, 9.81, 0.0])]
    g = np.array([base[i % directions] for i in range(6)])
    est = payload.identify_wrench_model(g, readings(g), [0.05] * 3 + [0.002] * 3)
    assert est.rank == rank
    if rank < 10:
        assert est.condition_number > 1e6
        assert payload.gravity_coverage(g).distinct == directions


def test_condition_number_is_column_scaled_and_unit_free() -> None:
    rng = np.random.default_rng(5)
    g = gravity_in(random_rotations(12, rng))
    A = payload.stack_wrench_regressor(g)
    c1 = payload.column_scaled_condition(A, np.tile([0.05] * 3 + [0.002] * 3, 12))
    c2 = payload.column_scaled_condition(A, np.tile([1.0] * 3 + [1.0] * 3, 12))
    # Force rows and torque rows touch different columns: their relative weights do not matter.
    assert c1 == pytest.approx(c2, rel=1e-9)
    assert c1 < 5.0


def test_tool_near_vertical_is_worse_conditioned() -> None:
    # Keeping the tool within 20 deg of vertical makes the estimate worse (docs/calibration.md).
    def ring(tilt_deg: float) -> np.ndarray:
        t = np.deg2rad(tilt_deg)
        return 9.81 * np.array([[np.sin(t) * np.cos(a), np.sin(t) * np.sin(a), np.cos(t)]
                                for a in np.linspace(0, 2 * np.pi, 8, endpoint=False)])

    narrow = np.vstack([[0, 0, 9.81], ring(20.0)])
    wide = np.vstack([[0, 0, 9.81], ring(60.0), ring(110.0)[::2]])
    sigma = [0.05] * 3 + [0.002] * 3
    std_narrow = payload.identify_wrench_model(narrow, readings(narrow), sigma).mass_std
    std_wide = payload.identify_wrench_model(wide, readings(wide), sigma).mass_std
    assert payload.column_scaled_condition(payload.stack_wrench_regressor(narrow)) > 3 * \
        payload.column_scaled_condition(payload.stack_wrench_regressor(wide))
    assert std_narrow > 2 * std_wide


def test_coverage_names_the_missing_directions() -> None:
    down = np.array([[0, 0, 9.81], [6.9, 0, 6.9], [0, 6.9, 6.9]])
    cov = payload.gravity_coverage(down)
    assert cov.distinct == 3
    assert set(cov.missing) == {"-x", "-y", "-z"}
    sphere = 9.81 * np.vstack([np.eye(3), -np.eye(3)])
    assert payload.gravity_coverage(sphere).missing == ()


def test_weighted_least_squares_matches_lstsq_and_weights_matter() -> None:
    rng = np.random.default_rng(6)
    A = rng.normal(size=(40, 5))
    x = rng.normal(size=5)
    sigma = rng.uniform(0.1, 2.0, size=40)
    y = A @ x + rng.normal(size=40) * sigma
    ls = payload.weighted_least_squares(A, y, sigma)
    ref = np.linalg.lstsq(A / sigma[:, None], y / sigma, rcond=None)[0]
    np.testing.assert_allclose(ls.x, ref, atol=1e-10)
    unweighted = np.linalg.lstsq(A, y, rcond=None)[0]
    assert not np.allclose(ls.x, unweighted, atol=1e-6)
    # Covariance: (A^T W^2 A)^-1 (scaled by chi2 when above 1).
    cov = np.linalg.inv((A / sigma[:, None]).T @ (A / sigma[:, None])) * max(ls.chi2_reduced, 1)
    np.testing.assert_allclose(ls.covariance, cov, rtol=1e-8)


def test_one_bad_axis_weight_does_not_spoil_the_torque_fit() -> None:
    # Rows weighted 1/sigma: a noisy force axis leaves the torque parameters (m c, tau0) exact,
    # and the mass is still found from the two good axes.
    rng = np.random.default_rng(7)
    g = gravity_in(random_rotations(12, rng))
    w = readings(g)
    w[:, 0] += rng.normal(size=12) * 1.0  # fx 1 N noise
    weighted = payload.identify_wrench_model(g, w, [1.0, 0.05, 0.05, 0.002, 0.002, 0.002])
    np.testing.assert_allclose(weighted.mass * weighted.com_in_sensor, MASS * COM, atol=1e-9)
    np.testing.assert_allclose(weighted.torque_bias, T0, atol=1e-9)
    equal = payload.identify_wrench_model(g, w, [0.05] * 3 + [0.002] * 3)
    assert abs(weighted.mass - MASS) < 0.5 * abs(equal.mass - MASS)


rotations = st.lists(st.tuples(*[st.floats(-np.pi, np.pi)] * 3), min_size=4, max_size=12)


@given(rotations, st.floats(0.2, 20.0), st.tuples(*[st.floats(-0.2, 0.2)] * 3))
def test_any_well_conditioned_pose_set_recovers_any_tool(rpys, mass, com) -> None:
    R = np.array([rpy_to_matrix(np.array(a)) for a in rpys])
    g = gravity_in(R)
    com = np.array(com)
    w = payload.tool_wrench_in_sensor(g, mass, com, F0, T0)
    est = payload.identify_wrench_model(g, w, [0.05] * 3 + [0.002] * 3)
    if est.condition_number > 1e4:
        return  # nearly degenerate draws identify nothing reliably; the caller refuses them
    assert est.mass == pytest.approx(mass, rel=1e-6)
    np.testing.assert_allclose(est.com_in_sensor, com, atol=1e-6)
    np.testing.assert_allclose(est.force_bias, F0, atol=1e-6)


# -- joint space ---------------------------------------------------------------------------------
def fake_jacobians(n: int, rng: np.random.Generator) -> np.ndarray:
    J = rng.normal(size=(n, 6, 7)) * 0.4
    J[:, :, 0] = 0.0
    J[:, 5, 0] = 1.0  # joint 1 about the vertical: gravity does no work on it
    return J


def joint_torques(J: np.ndarray, R: np.ndarray, offsets: np.ndarray) -> np.ndarray:
    out = []
    for Ji, Ri in zip(J, R, strict=True):
        force = MASS * STANDARD_GRAVITY
        moment = np.cross(Ri @ COM, force)
        out.append(Ji.T @ np.concatenate([force, moment]) + offsets)
    return np.array(out)


def test_joint_model_recovers_mass_com_and_offsets() -> None:
    rng = np.random.default_rng(8)
    J, R = fake_jacobians(12, rng), random_rotations(12, rng)
    offsets = rng.normal(size=7) * 0.5
    est = payload.identify_joint_model(J, R, joint_torques(J, R, offsets), np.full(7, 0.01))
    assert est.rank == 11
    assert est.mass == pytest.approx(MASS, abs=1e-9)
    np.testing.assert_allclose(est.com_in_sensor, COM, atol=1e-9)
    np.testing.assert_allclose(est.joint_offsets, offsets, atol=1e-9)


def test_joint_regressor_is_the_wrench_through_the_jacobian() -> None:
    rng = np.random.default_rng(9)
    J, R = fake_jacobians(1, rng)[0], random_rotations(1, rng)[0]
    phi = np.concatenate([[MASS], MASS * COM, np.zeros(7)])
    np.testing.assert_allclose(payload.joint_regressor(J, R) @ phi,
                               joint_torques(J[None], R[None], np.zeros(7))[0], atol=1e-12)


def test_joint_model_with_noise_is_within_tens_of_grams() -> None:
    rng = np.random.default_rng(10)
    J, R = fake_jacobians(12, rng), random_rotations(12, rng)
    tau = joint_torques(J, R, np.zeros(7)) + rng.normal(size=(12, 7)) * 0.05
    est = payload.identify_joint_model(J, R, tau, np.full(7, 0.05))
    assert abs(est.mass - MASS) < max(4 * est.mass_std, 0.05)
    assert abs(est.mass - MASS) < 0.05


# -- bias only -----------------------------------------------------------------------------------
def test_bias_only_from_one_and_two_poses() -> None:
    rng = np.random.default_rng(11)
    g = gravity_in(random_rotations(2, rng))
    w = readings(g)
    one = payload.estimate_bias(g[:1], w[:1], MASS, COM, [0.01] * 3 + [0.001] * 3)
    np.testing.assert_allclose(one.force_bias, F0, atol=1e-12)
    np.testing.assert_allclose(one.torque_bias, T0, atol=1e-12)
    np.testing.assert_allclose(one.residual_rms, 0.0, atol=1e-12)
    two = payload.estimate_bias(g, w, MASS, COM, [0.01] * 3 + [0.001] * 3)
    np.testing.assert_allclose(two.force_bias_std, 0.01 / np.sqrt(2))
    # A wrong mass shows as disagreement between the two poses.
    wrong = payload.estimate_bias(g, w, MASS + 0.1, COM, [0.01] * 3 + [0.001] * 3)
    assert np.max(wrong.residual_rms[:3]) > 0.1


# -- joint offsets only ---------------------------------------------------------------------------
def test_joint_bias_by_hand_one_pose() -> None:
    # One joint, a vertical arm of 0.5 m: the sensor at its end, gravity -z, the tool's weight
    # pulls along -z at a centre of mass 0.1 m out along the sensor's x (= base x). Torque about
    # the base y axis of the joint: r x F with r = (0.6, 0, 0), F = (0, 0, -m g): tau_y = 0.6 m g.
    # The Jacobian column of a y-axis joint at the sensor, 0.5 m along x: v = y x (0.5, 0, 0)
    # = (0, 0, -0.5), w = (0, 1, 0).
    J = np.array([[0.0], [0.0], [-0.5], [0.0], [1.0], [0.0]])
    m, c = 2.0, np.array([0.1, 0.0, 0.0])
    g = -STANDARD_GRAVITY[2]  # 9.81
    weight = 0.6 * m * g  # what the joint carries: 11.772 N·m
    est = payload.estimate_joint_bias(J[None], np.eye(3)[None], np.array([[weight + 0.25]]),
                                      m, c, [0.01])
    assert est.joint_offsets == pytest.approx([0.25], abs=1e-12)
    assert est.residual_rms == pytest.approx([0.0], abs=1e-12)


@given(st.integers(0, 2**32 - 1), st.integers(1, 6))
def test_joint_bias_recovers_any_offsets_and_shows_a_wrong_mass(seed: int, poses: int) -> None:
    rng = np.random.default_rng(seed)
    J, R = fake_jacobians(poses, rng), random_rotations(poses, rng)
    offsets = rng.normal(size=7) * 0.5
    tau = joint_torques(J, R, offsets)
    est = payload.estimate_joint_bias(J, R, tau, MASS, COM, np.full(7, 0.01))
    np.testing.assert_allclose(est.joint_offsets, offsets, atol=1e-9)
    np.testing.assert_allclose(est.joint_offsets_std, 0.01 / np.sqrt(poses))
    # The identified offsets make the full joint model exact in every pose.
    phi = np.concatenate([[MASS], MASS * COM, est.joint_offsets])
    np.testing.assert_allclose(payload.stack_joint_regressor(J, R) @ phi, tau.ravel(), atol=1e-9)
    if poses > 1:  # a wrong mass leaves the poses disagreeing (negative control)
        wrong = payload.estimate_joint_bias(J, R, tau, MASS + 0.2, COM, np.full(7, 0.01))
        assert np.max(wrong.residual_rms) > 1e-3
