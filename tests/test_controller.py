"""One control tick: the paper's equations in paper mode, and the invariants of every mode."""

from __future__ import annotations

from dataclasses import replace

import numpy as np
import pytest
from hypothesis import given
from hypothesis import strategies as st

from hgcli import session
from hgcli.core import compensation, controller
from hgcli.core.controller import AxisLock, HoldParams, Mode
from hgcli.core.spatial import Wrench
from hgcli.robot_model import JointLimits, read_limits

HOME = np.deg2rad([0.0, 30.0, 0.0, -90.0, 0.0, 60.0, 0.0])


@pytest.fixture(scope="module")
def params(tool, guide_config):
    return session.control_params(guide_config, tool, read_limits())


def paper_params(params):
    """The paper's open loop: no hold, no feed-forward, no acceleration or speed caps, and
    eq. (19) without the rotation's inertia."""
    return replace(
        params,
        groups=replace(params.groups, hysteresis=0.0),
        admittance=replace(
            params.admittance,
            max_linear_acceleration=np.inf,
            max_angular_acceleration=np.inf,
            max_tcp_speed=np.inf,
            max_tcp_angular_speed=np.inf,
            rotation_inertia=0.0,
        ),
        hold=HoldParams(gain_linear=0.0, gain_angular=0.0),
        ik=replace(params.ik, sigma_threshold=0.0),
        feedforward=None,
    )


def with_groups(params, **changes):
    """``params`` with the motion-group fields ``changes`` replaced."""
    return replace(params, groups=replace(params.groups, **changes))


def measured_with_hand(kin, params, f_hand_base, m_hand_base=np.zeros(3)) -> Wrench:
    """The raw reading for a hand wrench (base frame, at the grip point) on the resting tool."""
    R = kin.R_base_sensor
    g = compensation.tool_gravity_wrench_in_sensor(R, params.tool)
    f_s = R.T @ f_hand_base
    m_s = R.T @ m_hand_base + np.cross(params.grip_in_sensor, f_s)
    return Wrench(g.force + f_s + params.tool.force_bias, g.torque + m_s + params.tool.torque_bias)


def test_zero_hand_wrench_holds_still(kinematics, params) -> None:
    kin = kinematics.compute(HOME)
    raw = measured_with_hand(kin, params, np.zeros(3))
    state = controller.initial_state(kin, HOME, params, raw)
    for _ in range(20):
        out = controller.step(state, raw, kin, params)
        state = out.state
        np.testing.assert_allclose(out.twist.as_array(), 0.0, atol=1e-12)
        np.testing.assert_allclose(out.q_command, HOME, atol=1e-12)


def test_paper_mode_follows_eq18_and_eq21(kinematics, params) -> None:
    p = paper_params(params)
    kin = kinematics.compute(HOME)
    f_hand = np.array([2.0, 13.0, -1.0])  # y dominates
    raw = measured_with_hand(kin, p, f_hand)
    state = controller.initial_state(kin, HOME)
    out = controller.step(state, raw, kin, p)
    assert out.axis == 1
    db = p.admittance.translation
    v_expected = np.array([0.0, (13.0 - db.threshold) / db.damping, 0.0])
    np.testing.assert_allclose(out.twist.linear, v_expected, atol=1e-12)
    np.testing.assert_allclose(out.twist.angular, 0.0, atol=1e-12)
    qdot = np.linalg.pinv(kin.J_base_tcp) @ np.concatenate([v_expected, np.zeros(3)])
    np.testing.assert_allclose(out.q_command, HOME + qdot * p.dt, atol=1e-12)


def test_paper_mode_spin_by_hand(kinematics, params) -> None:
    p = paper_params(params)
    kin = kinematics.compute(HOME)
    z_tool = kin.R_base_sensor[:, 2]
    raw = measured_with_hand(kin, p, np.zeros(3), 1.4 * z_tool)
    out = controller.step(controller.initial_state(kin, HOME), raw, kin, p)
    assert out.rotation is controller.groups.Rotation.SPIN
    db = p.admittance.rotation
    w_expected = z_tool * (1.4 - db.threshold) / db.damping
    np.testing.assert_allclose(out.twist.angular, w_expected, atol=1e-12)
    np.testing.assert_allclose(out.twist.linear, 0.0, atol=1e-12)


def test_grip_point_push_is_not_a_moment(kinematics, params) -> None:
    kin = kinematics.compute(HOME)
    raw = measured_with_hand(kin, params, np.array([0.0, 15.0, 0.0]))
    assert np.linalg.norm(raw.torque) > 0.5  # the push has a moment about the sensor
    out = controller.step(controller.initial_state(kin, HOME, params, raw), raw, kin, params)
    np.testing.assert_allclose(out.moment_cmd_base, 0.0, atol=1e-9)


def test_exclusive_mode_spin_wins_over_translation(kinematics, params) -> None:
    p = with_groups(paper_params(params), mode=Mode.EXCLUSIVE)
    kin = kinematics.compute(HOME)
    raw = measured_with_hand(kin, p, np.array([0, 10.0, 0]), 1.0 * kin.R_base_sensor[:, 2])
    out = controller.step(controller.initial_state(kin, HOME), raw, kin, p)
    assert out.rotation is controller.groups.Rotation.SPIN
    assert out.axis == -1
    np.testing.assert_allclose(out.twist.linear, 0.0, atol=1e-12)


def test_free_mode_moves_every_axis(kinematics, params) -> None:
    p = with_groups(paper_params(params), mode=Mode.FREE)
    kin = kinematics.compute(HOME)
    raw = measured_with_hand(kin, p, np.array([6.0, 10.0, 0.0]))
    out = controller.step(controller.initial_state(kin, HOME), raw, kin, p)
    assert out.twist.linear[0] > 0 and out.twist.linear[1] > 0


def test_axis_lock_in_base_frame(kinematics, params) -> None:
    p = with_groups(paper_params(params), axis_lock=AxisLock(mask=np.array([1, 0, 1, 1, 1, 1.0])))
    kin = kinematics.compute(HOME)
    raw = measured_with_hand(kin, p, np.array([6.0, 10.0, 0.0]))
    out = controller.step(controller.initial_state(kin, HOME), raw, kin, p)
    assert out.axis == 0  # y is locked, x takes over
    assert out.twist.linear[1] == 0.0


comp = st.floats(-60.0, 60.0, allow_nan=False)
torque = st.floats(-5.0, 5.0, allow_nan=False)


@given(st.tuples(comp, comp, comp), st.tuples(torque, torque, torque), st.sampled_from(list(Mode)))
def test_invariants_for_any_hand_wrench(kinematics, params, f, m, mode) -> None:
    p = replace(
        with_groups(params, mode=mode),
        hold=HoldParams(gain_linear=0.0, gain_angular=0.0),
        admittance=replace(
            params.admittance, max_linear_acceleration=np.inf, max_angular_acceleration=np.inf
        ),
    )
    kin = kinematics.compute(HOME)
    raw = measured_with_hand(kin, p, np.array(f), np.array(m))
    state0 = controller.initial_state(kin, HOME, p, raw)
    out = controller.step(state0, raw, kin, p)
    v, w = out.twist.linear, out.twist.angular
    assert np.linalg.norm(v) <= p.admittance.max_tcp_speed + 1e-12
    assert np.linalg.norm(w) <= p.admittance.max_tcp_angular_speed + 1e-12
    qdot = (out.state.q_cmd - state0.q_cmd) / p.dt
    assert np.all(np.abs(qdot) <= p.ik.qdot_max * (1 + 1e-9))
    if mode is not Mode.FREE:
        assert np.count_nonzero(np.abs(v) > 1e-12) <= 1
    if mode is Mode.EXCLUSIVE:
        assert not (np.any(np.abs(v) > 1e-12) and np.any(np.abs(w) > 1e-12))


def test_acceleration_is_bounded(kinematics, params) -> None:
    kin = kinematics.compute(HOME)
    raw = measured_with_hand(kin, params, np.array([0, 40.0, 0]))
    state = controller.initial_state(kin, HOME, params, raw)
    previous = np.zeros(3)
    for _ in range(50):
        out = controller.step(state, raw, kin, params)
        state = out.state
        dv = np.linalg.norm(state.twist[:3] - previous) / params.dt
        assert dv <= params.admittance.max_linear_acceleration * (1 + 1e-9)
        previous = state.twist[:3]


def test_params_take_the_joint_count_from_the_limits(tool, guide_config) -> None:
    six = JointLimits(
        q_min=np.full(6, -3.0), q_max=np.full(6, 3.0), qdot_max=np.full(6, 2.0), tau_max=np.ones(6)
    )
    p = session.control_params(guide_config, tool, six)
    assert p.ik.q_min.shape == p.ik.q_max.shape == p.ik.qdot_max.shape == (6,)
    assert p.feedforward is not None and p.feedforward.joint_stiffness.shape == (6,)


def test_params_follow_the_config_sections(tool, guide_config) -> None:
    cfg = guide_config.model_copy(
        update={
            "hold": guide_config.hold.model_copy(update={"deflection_feedforward": False}),
            "axes": guide_config.axes.model_copy(update={"frame": "user", "free": ["z"]}),
        }
    )
    p = session.control_params(cfg, tool, read_limits())
    assert p.feedforward is None
    np.testing.assert_array_equal(p.groups.axis_lock.mask, [0, 0, 1, 0, 0, 0])
    assert p.groups.axis_lock.R_base_user is not None
    assert p.hold.gain_linear == cfg.hold.gain_linear
    assert p.ik.nullspace_gain == cfg.redundancy.gain
    assert p.groups.switch_dwell == cfg.switch_dwell_s
