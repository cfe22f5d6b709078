"""Eq. (S4): the position servo's lag fed forward (``controller.servo_lag``), its config, and
its place in the step: by hand, its invariants, and no start-up jump."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from hgcli import session
from hgcli.config import GuideConfig, validate
from hgcli.core import controller
from hgcli.core.control_params import ServoLagParams
from hgcli.errors import ConfigError

ROOT = Path(__file__).resolve().parent.parent


def test_the_servo_lag_by_hand() -> None:
    p = ServoLagParams(np.array([1e-3, 2e-3]), np.array([0.016, 0.0]), smoothing=0.02)
    dq = controller.servo_lag(np.array([0.02, -0.1]), p)
    # 1e-3 tanh(1) + 0.016 * 0.02; 2e-3 tanh(-5) + 0
    assert dq == pytest.approx([1e-3 * 0.7615941559557649 + 3.2e-4,
                                2e-3 * -0.9999092042625951], rel=1e-12)  # fmt: skip


lags = st.lists(st.floats(0.0, 0.01), min_size=7, max_size=7).map(np.array)
speeds = st.lists(st.floats(-2.0, 2.0), min_size=7, max_size=7).map(np.array)


@settings(max_examples=200, deadline=None)
@given(c=lags, d=st.lists(st.floats(0.0, 0.2), min_size=7, max_size=7).map(np.array),
       qdot=speeds, vs=st.floats(1e-3, 1.0))  # fmt: skip
def test_the_servo_lag_is_odd_bounded_and_zero_at_rest(c, d, qdot, vs) -> None:
    p = ServoLagParams(c, d, smoothing=vs)
    dq = controller.servo_lag(qdot, p)
    assert np.array_equal(controller.servo_lag(-qdot, p), -dq)  # the same lag either way
    assert np.all(np.abs(dq) <= c + d * np.abs(qdot) + 1e-15)  # never more than the model's
    assert np.all(dq * qdot >= 0.0)  # ahead of the motion, never behind it
    assert not controller.servo_lag(np.zeros(7), p).any()  # at rest: nothing


def _guide(**hold: object) -> GuideConfig:
    from hgcli.config import read_toml

    data = read_toml(ROOT / "configs" / "guide.toml")
    data["hold"].update(hold)
    return validate(GuideConfig, data, "test")


def test_the_config_gives_both_lags_per_joint_or_none(base_limits) -> None:  # noqa: ANN001
    assert session.servo_lag(_guide(), base_limits) is None  # as shipped: off
    p = session.servo_lag(_guide(servo_lag_coulomb=[1e-4] * 6 + [2e-3],
                                 servo_lag_velocity=0.016), base_limits)  # fmt: skip
    assert p.coulomb[-1] == 2e-3 and np.all(p.velocity == 0.016) and p.smoothing == 0.02
    with pytest.raises(ConfigError, match="servo_lag_velocity without its pair"):
        _guide(servo_lag_velocity=0.016)
    with pytest.raises(ConfigError, match="hold.servo_lag_coulomb"):
        _guide(servo_lag_coulomb=0.05, servo_lag_velocity=0.016)  # above 0.01 rad
    with pytest.raises(ConfigError, match="hold.servo_lag_velocity"):
        _guide(servo_lag_coulomb=0.001, servo_lag_velocity=-0.1)
    with pytest.raises(ConfigError, match="hold.servo_lag_coulomb: 3 values for 7 joints"):
        session.servo_lag(_guide(servo_lag_coulomb=[1e-3] * 3, servo_lag_velocity=0.0),
                          base_limits)  # fmt: skip


@pytest.fixture
def base_limits():  # noqa: ANN201
    from hgcli.robot_model import read_limits

    return read_limits()


def test_a_moving_command_is_sent_ahead_by_the_lag_and_the_first_one_is_not(
    base_limits,  # noqa: ANN001
) -> None:
    """In the step: the command sent is the integrated one plus eq. (S4) of the joint speed;
    at rest (the first tick of a run) nothing is added, so the first command is what the robot
    executes. Negative control: the same ticks without the lag. (The deflection feed-forward
    is off in both, so that the command sent and the integrated one differ by the lag alone.)"""
    from hgcli.core import compensation
    from hgcli.core.spatial import Wrench

    tool = session.load_tool("default")
    kinematics = session.make_kinematics(tool)
    q = np.deg2rad([-12.0, 30.0, 0.0, -90.0, 0.0, 60.0, 0.0])
    kin = kinematics.compute(q)
    runs = {}
    for name, lag in (("lag", {"servo_lag_coulomb": 1e-3, "servo_lag_velocity": 0.016}),
                      ("none", {})):  # fmt: skip
        cfg = _guide(deflection_feedforward=False, **lag)
        params = session.control_params(cfg.model_copy(update={"engine": "numpy"}), tool,
                                        base_limits)  # fmt: skip
        g = compensation.tool_gravity_wrench_in_sensor(kin.R_base_sensor, params.tool)
        rest = Wrench(g.force, g.torque)
        push = Wrench(g.force + kin.R_base_sensor.T @ np.array([0.0, 15.0, 0.0]), g.torque)
        first = moving = controller.step(controller.initial_state(kin, q, params, rest),
                                         rest, kin, params)  # fmt: skip
        for _ in range(300):  # 0.3 s of a 15 N push: the command moves
            previous, moving = moving, controller.step(moving.state, push, kin, params)
        runs[name] = (first, previous, moving, params)
    first, previous, moving, params = runs["lag"]
    assert np.max(np.abs(first.q_command - q)) < 1e-12  # no start-up jump
    qdot = (moving.state.q_cmd - previous.state.q_cmd) / params.dt
    assert np.abs(qdot).max() > 0.02  # it moves
    expected = controller.servo_lag(qdot, params.servo_lag)
    assert moving.q_command - moving.state.q_cmd == pytest.approx(expected, abs=1e-12)
    assert np.abs(expected).max() > 5e-4
    _, _, none, _ = runs["none"]
    assert np.array_equal(none.q_command, none.state.q_cmd)  # negative control: nothing added


def test_the_servo_lag_fit_by_hand_and_its_clip() -> None:
    """Eq. (S5): two speeds determine c and d; a negative lag (noise) is clipped at 0."""
    from hgcli.core.stiffness import servo_lag_fit

    v, vs = np.array([0.05, 0.15]), 0.02
    c, d = np.array([2e-3, 1e-5]), np.array([0.016, 0.0])
    lag = c * np.tanh(v[:, None] / vs) + d * v[:, None]
    fc, fd = servo_lag_fit(v, lag, vs)
    assert fc == pytest.approx(c, rel=1e-9) and fd == pytest.approx(d, abs=1e-12)
    fc, fd = servo_lag_fit(v, -lag, vs)  # ahead of the command: not a lag
    assert not fc.any() and not fd.any()


@settings(max_examples=100, deadline=None)
@given(c=st.floats(0.0, 0.01), d=st.floats(0.0, 0.2), v1=st.floats(0.01, 0.1),
       dv=st.floats(0.02, 0.5), vs=st.floats(0.005, 0.1))  # fmt: skip
def test_the_servo_lag_fit_recovers_any_lag(c, d, v1, dv, vs) -> None:
    from hgcli.core.stiffness import servo_lag_fit

    v = np.array([v1, v1 + dv, v1 + 2 * dv])
    lag = (c * np.tanh(v / vs) + d * v)[:, None]
    fc, fd = servo_lag_fit(v, lag, vs)
    assert fc[0] == pytest.approx(c, abs=1e-9) and fd[0] == pytest.approx(d, abs=1e-8)


@given(amplitude=st.floats(0.01, 0.1), speed=st.floats(0.02, 0.3))
def test_a_stretch_ends_at_its_amplitude_at_its_speed(amplitude, speed) -> None:
    from hgcli.calibration.servolag import stretch

    period = 0.001
    if round(amplitude / speed / period) < 201:  # cruising shorter than a ramp: refused
        with pytest.raises(ValueError, match="no constant-speed stretch"):
            stretch(amplitude, speed, 0.1, period)
        return
    x = stretch(amplitude, speed, 0.1, period)
    v = np.diff(np.concatenate([[0.0], x])) / period
    assert abs(x[-1] - amplitude) <= speed * period and np.all(v > 0.0)  # within a tick's travel
    assert v.max() == pytest.approx(speed, rel=1e-12)  # the cruise at exactly the speed
    assert np.array_equal(stretch(-amplitude, speed, 0.1, period), -x)  # the other way


def _cli(capsys, *args: str) -> tuple[int, str, str]:  # noqa: ANN001
    from hgcli.cli.main import main

    code = main(list(args))
    out = capsys.readouterr()
    return code, out.out, out.err


def test_one_identification_at_a_time(capsys, tmp_path) -> None:  # noqa: ANN001
    code, _, err = _cli(capsys, "calibrate", "--servo-lag", "--joint-stiffness",
                        "--out", str(tmp_path / "run"))  # fmt: skip
    assert code != 0 and "--servo-lag" in err and "one at a time" in err
    assert not (tmp_path / "run").exists()


@pytest.mark.slow
def test_the_command_writes_a_guide_config_with_the_lags(capsys, tmp_path) -> None:  # noqa: ANN001
    from hgcli.config import load

    run = tmp_path / "run"
    code, out, err = _cli(capsys, "calibrate", "--servo-lag", "-R", "profile=realistic",
                          "--out", str(run))  # fmt: skip
    assert code == 0, err
    assert "identified" not in err and "wrote" in out
    guide = load(GuideConfig, run / "guide.toml")
    c, d = np.asarray(guide.hold.servo_lag_coulomb), np.asarray(guide.hold.servo_lag_velocity)
    assert c.shape == d.shape == (7,)
    assert 1e-3 < c[6] < 3e-3 and np.all((d > 0.01) & (d < 0.03))  # the twin's wrist, its damping
    base = load(GuideConfig, ROOT / "configs" / "guide.toml")
    assert guide.model_dump(exclude={"hold"}) == base.model_dump(exclude={"hold"})  # the rest kept
    assert (run / "report.json").exists() and (run / "report.txt").exists()


def test_a_robot_that_does_not_report_its_command_is_refused_in_one_line() -> None:
    from hgcli.calibration.errors import CalibrationError
    from hgcli.calibration.servolag import LagProbe, LagSettings
    from hgcli.plugin_api import RobotState

    q = np.zeros(7)
    probe = LagProbe(7, 0.001, LagSettings())
    with pytest.raises(CalibrationError, match="q_commanded") as info:
        probe.start(RobotState(0.0, q, q, q), None, None)  # type: ignore[arg-type]
    assert "\n" not in str(info.value)
    probe.start(RobotState(0.0, q, q, q, q_commanded=q), None, None)  # type: ignore[arg-type]
    assert probe.finished is None  # negative control: with it, the probe starts


@pytest.mark.parametrize("near_upper_limit", [False, True])
def test_the_probe_measures_a_servo_that_lags_either_way(near_upper_limit: bool) -> None:
    """The probe driven against a servo model that lags c tanh(v / v_s) + d v behind its
    command and sags by a constant load: eq. (S5) on its half differences gives c and d back,
    whether a joint moves out towards its upper limit or (no room there) its lower one. A
    joint without room either way is refused."""
    from hgcli.calibration.errors import CalibrationError
    from hgcli.calibration.servolag import LagProbe, LagSettings
    from hgcli.core.stiffness import servo_lag_fit
    from hgcli.plugin_api import RobotState

    n, dt = 2, 0.001
    c, d, sag = np.array([2e-3, 5e-5]), np.array([0.016, 0.02]), np.array([1e-3, -2e-3])
    settings = LagSettings()
    q0 = np.zeros(n)
    q_max = np.array([0.12, 1.0]) if near_upper_limit else np.ones(n)  # A1: 0.02 rad of room
    probe = LagProbe(n, dt, settings, -np.ones(n), q_max)
    zeros = np.zeros(n)
    probe.start(RobotState(0.0, q0, zeros, zeros, q_commanded=q0), None, None)  # type: ignore[arg-type]
    assert list(probe.sense) == ([-1.0, 1.0] if near_upper_limit else [1.0, 1.0])
    previous = command = q0
    while probe.finished is None:
        v = (command - previous) / dt
        q = command - c * np.tanh(v / settings.smoothing) - d * v - sag
        state = RobotState(0.0, q, zeros, zeros, q_commanded=command)
        previous, command = command, probe.step(state, None, None).q  # type: ignore[arg-type]
        assert np.all(command <= q_max - LagProbe.LIMIT_MARGIN + 1e-12)
    fc, fd = servo_lag_fit(np.array(settings.speeds), probe.lag(), settings.smoothing)
    assert fc == pytest.approx(c, rel=1e-6) and fd == pytest.approx(d, rel=1e-6)
    if near_upper_limit:  # negative control: the lag read with the wrong sense is not a lag
        wrong = np.ones(n)
        assert np.any((wrong * (probe.errors[:, :, 0] - probe.errors[:, :, 1]) / 2.0)[:, 0] < 0)
        with pytest.raises(CalibrationError, match="A1 at 0.0 deg has no room"):
            LagProbe(n, dt, settings, np.array([-0.12, -1.0]), q_max).start(
                RobotState(0.0, q0, zeros, zeros, q_commanded=q0), None, None)  # type: ignore[arg-type]
