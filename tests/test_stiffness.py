"""Joint stiffness from motor steps with the tool clamped: eq. (S1)-(S2) of hgcli.core.stiffness,
and the procedure on the faithful twin's fixture (hgcli.calibration.stiffness)."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from hgcli import api
from hgcli.calibration import stiffness as procedure
from hgcli.config import load_tool
from hgcli.core import stiffness
from hgcli.session import make_kinematics


def test_two_springs_in_series_by_hand() -> None:
    # One clamped direction, two joints moving it alike (J = [1 1]), K = (1, 2): stepping the
    # first motor by 1 moves the links along the null space (1, -1) by a = K1 / (K1 + K2) = 1/3;
    # both springs then carry the same torque, K (dq - dtheta) = (-2/3, -2/3).
    J, K = np.array([[1.0, 1.0]]), np.array([1.0, 2.0])
    d_q, d_tau = stiffness.clamped_response(J, K, np.array([1.0, 0.0]))
    np.testing.assert_allclose(d_q, [1 / 3, -1 / 3], atol=1e-12)
    np.testing.assert_allclose(d_tau, [-2 / 3, -2 / 3], atol=1e-12)
    # Eq. (S2): J diag(d_tau) c = -J d_theta, i.e. -2/3 c1 - 2/3 c2 = -1: c1 + c2 = 3/2. ✓
    A, b = stiffness.equations(stiffness.FixtureStep(J, np.array([1.0, 0.0]), d_tau))
    np.testing.assert_allclose(A @ (1.0 / K), b, atol=1e-12)


def _arm_steps(K: np.ndarray, rng: np.random.Generator, n: int = 7) -> list[stiffness.FixtureStep]:
    J = rng.normal(size=(6, n)) * np.array([0.5, 0.5, 0.5, 1.0, 1.0, 1.0])[:, None]
    steps = []
    for i in range(n):
        d_theta = np.zeros(n)
        d_theta[i] = 2e-3
        _, d_tau = stiffness.clamped_response(J, K, d_theta)
        steps.append(stiffness.FixtureStep(J, d_theta, d_tau))
    return steps


def test_the_servo_stiffness_by_hand() -> None:
    # Eq. (S3), K_servo = -d_tau / (d_cmd - d_theta), per joint. A1: 0.5 mrad of error holds
    # 10 N·m: 2e4. A2: the motor reached its command (integral action): inf. A3: an error that
    # does not oppose the load (friction held it): inf.
    k = stiffness.servo_stiffness(
        np.array([2e-3, 2e-3, 2e-3]), np.array([1.5e-3, 2e-3, 2.2e-3]), np.array([-10.0, -5, -3])
    )
    np.testing.assert_allclose(k[0], 2e4, rtol=1e-12)
    assert np.isinf(k[1]) and np.isinf(k[2])


@settings(max_examples=100, deadline=None)
@given(
    servo=st.floats(50.0, 1e6),
    step=st.floats(1e-4, 1e-2),
    load=st.floats(0.5, 50.0),
    sign=st.sampled_from([-1.0, 1.0]),
)
def test_the_servo_stiffness_is_recovered_whatever_its_size(
    servo: float, step: float, load: float, sign: float
) -> None:
    # The servo's error under a load is load / K_servo; where it is above the floor the
    # identification gives K_servo back, and below it (a servo stiff against this load) inf.
    d_tau = np.array([-sign * load])
    error = load / servo
    k = stiffness.servo_stiffness(np.array([sign * step]), np.array([sign * (step - error)]), d_tau)
    if error > 1.01 * stiffness.SERVO_ERROR_FLOOR * step:
        np.testing.assert_allclose(k, servo, rtol=1e-6)
    elif error < 0.99 * stiffness.SERVO_ERROR_FLOOR * step:
        assert np.isinf(k).all()


def test_the_feed_forward_divides_by_both_springs_in_series() -> None:
    from hgcli.config import GuideConfig, validate
    from hgcli.session import feedforward_stiffness

    limits = api.JointLimits(np.full(3, -1.0), np.full(3, 1.0), np.ones(3), np.ones(3))
    both = validate(GuideConfig, {"hold": {"joint_stiffness": 1e4,
                                           "servo_stiffness": [1e4, 4e4, 1e9]}}, "t")
    # the largest servo stiffness (a servo without error) leaves the transmission's alone
    np.testing.assert_allclose(feedforward_stiffness(both, limits), [5e3, 8e3, 1e4], rtol=1e-5)
    alone = validate(GuideConfig, {"hold": {"joint_stiffness": 1e4}}, "t")
    np.testing.assert_array_equal(feedforward_stiffness(alone, limits), np.full(3, 1e4))


@settings(max_examples=40, deadline=None)
@given(
    st.lists(st.floats(3e3, 3e4), min_size=7, max_size=7),
    st.integers(0, 2**31 - 1),
    st.floats(0.1, 10.0),
)
def test_the_fit_recovers_any_stiffness_and_scales_with_it(
    values: list[float], seed: int, scale: float
) -> None:
    K = np.array(values)
    steps = _arm_steps(K, np.random.default_rng(seed))
    fit = stiffness.identify(steps, length_scale=0.8)
    np.testing.assert_allclose(fit.stiffness, K, rtol=1e-7)
    scaled = stiffness.identify(_arm_steps(scale * K, np.random.default_rng(seed)), 0.8)
    np.testing.assert_allclose(scaled.stiffness, scale * K, rtol=1e-7)


def test_steps_that_miss_a_joint_are_refused() -> None:
    K = np.full(7, 1e4)
    steps = _arm_steps(K, np.random.default_rng(1))
    lazy = [stiffness.FixtureStep(s.J, s.d_theta, s.d_tau * np.r_[np.ones(6), 0.0]) for s in steps]
    with pytest.raises(ValueError, match=r"joint\(s\) \[7\]"):
        stiffness.identify(lazy)


def _measure(
    fixture: bool, twin: dict | None = None
) -> tuple[procedure.StiffnessResult, np.ndarray, np.ndarray]:
    tool = load_tool("default")
    ctx = api.PluginContext(tool=tool, period=0.001, seed=0)
    robot = api.load_robot(
        "sim", {"profile": "realistic", "twin": {"fixture": fixture, **(twin or {})}}, ctx
    )
    source = api.load_wrench_source("ft", {}, ctx)
    # The shipped timing for the fit (A6 and A7, short levers, need the settling); the refusal
    # of an unclamped tool comes at the first joint either way.
    timing = (
        procedure.StiffnessSettings()
        if fixture
        else procedure.StiffnessSettings(ramp_s=0.15, settle_s=0.3, average_s=0.2)
    )
    with robot, source:
        result = procedure.measure(
            robot, source, make_kinematics(tool), np.full(7, 1e4), 0.001, timing
        )
        return result, robot.true_stiffness, robot.true_servo_stiffness


@pytest.mark.slow
def test_the_twins_clamped_joints_are_identified() -> None:
    # Linear transmissions (no softening): the fit is the physics' stiffness; measured within
    # 1.4 % on seed 0, asserted within 3 %. The shipped nominal (1e4) is off by up to 30 %.
    result, true, servo = _measure(True, {"softening": 0.0})
    error = np.abs(result.fit.stiffness / true - 1.0)
    assert error.max() < 0.03, error
    assert np.abs(1e4 / true - 1.0).max() > 0.1  # what the identification replaces
    # Eq. (S3), the servo's own stiffness (535 N·m/rad on A7 to 5.3e4 on A2): measured within
    # 0.8 % (the motor's Coulomb friction holds a little of the load), asserted within 3 %.
    servo_error = np.abs(result.servo_stiffness / servo - 1.0)
    assert servo_error.max() < 0.03, servo_error


@pytest.mark.slow
def test_an_unclamped_tool_stops_at_the_first_step() -> None:
    # Negative control of the fixture: without it the arm follows the motor, the joint is not
    # wound, and the procedure refuses before stepping a second joint.
    with pytest.raises(procedure.NotClampedError, match="not held in a fixture"):
        _measure(False)


def _cli(capsys, *args: str) -> tuple[int, str, str]:  # noqa: ANN001
    from hgcli.cli.main import main

    code = main(list(args))
    out = capsys.readouterr()
    return code, out.out, out.err


@pytest.mark.slow
def test_the_command_writes_a_guide_config_that_hg_guide_reads(capsys, tmp_path) -> None:  # noqa: ANN001
    from hgcli.config import GuideConfig, load

    run = tmp_path / "run"
    code, out, err = _cli(
        capsys,
        "calibrate",
        "--joint-stiffness",
        "-R",
        "profile=realistic",
        "-R",
        "twin.fixture=true",
        "--out",
        str(run),
    )
    assert code == 0, err
    assert "identified" in out and "wrote" in out
    guide = load(GuideConfig, run / "guide.toml")
    values = np.asarray(guide.hold.joint_stiffness)
    assert values.shape == (7,) and not np.allclose(values, 1e4)
    servo = np.asarray(guide.hold.servo_stiffness)
    assert servo.shape == (7,) and np.all(np.isfinite(servo)) and servo.min() > 100.0
    base = load(GuideConfig, Path("configs/guide.toml").resolve())
    assert guide.model_dump(exclude={"hold"}) == base.model_dump(exclude={"hold"})  # the rest kept
    assert (run / "report.json").exists() and (run / "report.txt").exists()


@pytest.mark.slow
def test_the_command_without_a_fixture_refuses_in_one_line(capsys, tmp_path) -> None:  # noqa: ANN001
    run = tmp_path / "run"
    code, _, err = _cli(
        capsys, "calibrate", "--joint-stiffness", "-R", "profile=realistic", "--out", str(run)
    )
    assert code == 2
    assert err.count("\n") == 1 and "not held in a fixture" in err, err
    assert not run.exists()  # no empty run folder left behind
