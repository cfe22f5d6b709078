"""Stage 7's deflection feed-forward at rest: eq. (F1), the hand's share of the wrench."""

from __future__ import annotations

from dataclasses import replace

import numpy as np
import pytest
from hypothesis import given
from hypothesis import strategies as st

from hgcli import session
from hgcli.core import compensation, controller
from hgcli.core.controller import FeedforwardParams, hand_share
from hgcli.core.spatial import Wrench
from hgcli.robot_model import read_limits

HOME = np.deg2rad([0.0, 30.0, 0.0, -90.0, 0.0, 60.0, 0.0])
FF = FeedforwardParams(np.full(7, 1e4), cutoff_hz=2.0, rest_cutoff_hz=2.0, hand_force=0.5)


@pytest.fixture(scope="module")
def params(tool, guide_config):
    return session.control_params(guide_config, tool, read_limits())


def test_hand_share_by_hand() -> None:
    # s = clip(|f| / f0 - 1, 0, 1), f0 = 0.5 N
    assert hand_share(0.0, 0.5) == 0.0
    assert hand_share(0.4, 0.5) == 0.0
    assert hand_share(0.5, 0.5) == 0.0
    assert hand_share(0.75, 0.5) == pytest.approx(0.5)
    assert hand_share(1.0, 0.5) == 1.0
    assert hand_share(15.0, 0.5) == 1.0
    assert hand_share(0.1, 0.0) == 1.0  # f0 = 0: the measured wrench always


@given(st.floats(0.0, 50.0), st.floats(0.0, 50.0), st.floats(0.01, 10.0))
def test_hand_share_is_a_monotone_ramp_without_steps(a: float, b: float, f0: float) -> None:
    sa, sb = hand_share(a, f0), hand_share(b, f0)
    assert 0.0 <= sa <= 1.0
    if a <= b:
        assert sa <= sb
    assert abs(sa - sb) <= abs(a - b) / f0 + 1e-12  # Lipschitz: the feed-forward never steps


def _reading(kin, tool, hand_sensor: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """The unbiased reading and the hand wrench [f; tau] (sensor frame) for a hand force."""
    g = compensation.tool_gravity_wrench_in_sensor(kin.R_base_sensor, tool)
    raw = Wrench(g.force + hand_sensor + tool.force_bias, g.torque + tool.torque_bias)
    hand = compensation.hand_wrench_in_sensor(raw, kin.R_base_sensor, tool).as_array()
    unbiased = np.concatenate([raw.force - tool.force_bias, raw.torque - tool.torque_bias])
    return unbiased, hand


def test_at_rest_a_force_that_is_no_hand_feeds_forward_the_weight_alone(
    kinematics, params
) -> None:
    kin = kinematics.compute(HOME)
    tool = params.tool
    g = compensation.tool_gravity_wrench_in_sensor(kin.R_base_sensor, tool).as_array()
    filtered = g + np.array([1.0, -2.0, 0.5, 0.01, 0.02, -0.03])  # what the low-pass holds
    small, hand_small = _reading(kin, tool, np.array([0.3, -0.1, 0.2]))  # 0.37 N: no hand
    half, hand_half = _reading(kin, tool, np.array([0.0, 0.75, 0.0]))  # s = 0.5
    full, hand_full = _reading(kin, tool, np.array([0.0, 2.0, 0.0]))  # a hand
    np.testing.assert_allclose(
        controller.fed_forward(filtered, small, hand_small, False, FF), g, atol=1e-12
    )
    np.testing.assert_allclose(
        controller.fed_forward(filtered, half, hand_half, False, FF),
        g + 0.5 * (filtered - g), atol=1e-12,
    )  # fmt: skip
    assert controller.fed_forward(filtered, full, hand_full, False, FF) is filtered
    # Moving, or with eq. (F1) off (the negative control): the low-passed wrench as it is
    assert controller.fed_forward(filtered, small, hand_small, True, FF) is filtered
    off = replace(FF, hand_force=0.0)
    assert controller.fed_forward(filtered, small, hand_small, False, off) is filtered
    # stage 7's low-pass itself is eq. (F1)'s neither way: it follows the reading at 2 Hz
    ff, deflected = controller.feedforward(filtered, small, hand_small, kin, False, FF, 1e-3)
    alpha = 1.0 - np.exp(-2.0 * np.pi * FF.rest_cutoff_hz * 1e-3)
    np.testing.assert_allclose(ff, filtered + alpha * (small - filtered), atol=1e-12)
    np.testing.assert_allclose(deflected, controller.deflection(kin, g, FF.joint_stiffness),
                               atol=1e-12)  # fmt: skip


@given(st.lists(st.floats(-1.0, 1.0), min_size=7, max_size=7),
       st.lists(st.floats(-0.28, 0.28), min_size=3, max_size=3),
       st.lists(st.floats(-5.0, 5.0), min_size=6, max_size=6))  # fmt: skip
def test_in_any_pose_a_hand_under_f0_feeds_forward_the_weight_alone(
    kinematics, params, u: list[float], f: list[float], held: list[float]
) -> None:
    """The gravity compensation's sign in many poses: with the hand under f0 (|f| < 0.49 N),
    the wrench fed forward is exactly what eq. (1)-(6) call the tool's weight, whatever the
    sensor's orientation and whatever the low-pass holds."""
    limits = read_limits()
    q = limits.q_min + (limits.q_max - limits.q_min) * (0.5 + 0.45 * np.asarray(u))
    kin = kinematics.compute(q)
    tool = params.tool
    w, hand = _reading(kin, tool, np.asarray(f))
    g = compensation.tool_gravity_wrench_in_sensor(kin.R_base_sensor, tool).as_array()
    used = controller.fed_forward(w + np.asarray(held), w, hand, False, FF)
    np.testing.assert_allclose(used, g, atol=1e-9)


def test_a_held_pose_ignores_a_force_that_is_no_hand(kinematics, params) -> None:
    """Hands off with the sensor's bias off by 0.4 N: the controller holds the pose the same
    as with no error at all; before eq. (F1) it deflected the command by the bias."""
    kin = kinematics.compute(HOME)
    p = replace(params, feedforward=replace(params.feedforward, hand_force=0.5))
    R = kin.R_base_sensor
    g = compensation.tool_gravity_wrench_in_sensor(R, p.tool)
    exact = Wrench(g.force + p.tool.force_bias, g.torque + p.tool.torque_bias)
    drifted = Wrench(exact.force + R.T @ np.array([0.0, 0.0, 0.4]), exact.torque)

    def hold(reading: Wrench, params) -> np.ndarray:  # type: ignore[no-untyped-def]
        state = controller.initial_state(kin, HOME, params, exact)
        for _ in range(500):
            out = controller.step(state, reading, kin, params)
            state = out.state
        return out.q_command

    np.testing.assert_allclose(hold(drifted, p), hold(exact, p), atol=1e-12)
    # Negative control: eq. (F1) off, the bias is fed forward as a hand
    p0 = replace(p, feedforward=replace(p.feedforward, hand_force=0.0))
    assert np.abs(hold(drifted, p0) - hold(exact, p0)).max() > 1e-7
