"""Gravity compensation, eq. (1)-(3), (5)-(6): hand computations and invariants in any pose."""

from __future__ import annotations

import numpy as np
from hypothesis import given
from hypothesis import strategies as st

from hgcli.core import compensation
from hgcli.core.compensation import ToolParameters
from hgcli.core.spatial import Wrench, exp_so3, rpy_to_matrix

finite = st.floats(-1.0, 1.0, allow_nan=False)
vec3 = st.tuples(finite, finite, finite).map(np.array)
rotations = st.tuples(
    st.floats(-np.pi, np.pi), st.floats(-np.pi, np.pi), st.floats(-np.pi, np.pi)
).map(lambda a: rpy_to_matrix(np.array(a)))


def test_eq1_tool_pointing_down_by_hand() -> None:
    # Tool pointing down: sensor z = -base z, x = base x (rotation of pi about x).
    R_base_sensor = np.diag([1.0, -1.0, -1.0])
    tool = ToolParameters(mass=2.0, com_in_sensor=np.array([0.0, 0.0, 0.1]))
    # The weight (0, 0, -19.62) N in the base frame is (0, 0, +19.62) N in the sensor frame.
    weight = compensation.tool_weight_in_sensor(R_base_sensor, tool)
    np.testing.assert_allclose(weight, [0.0, 0.0, 19.62])
    # A hand pushing 5 N along base +y adds (0, -5, 0) in the sensor frame.
    measured = Wrench(np.array([0.0, -5.0, 19.62]), np.zeros(3))
    hand = compensation.hand_wrench_in_sensor(measured, R_base_sensor, tool)
    np.testing.assert_allclose(hand.force, [0.0, -5.0, 0.0], atol=1e-12)
    np.testing.assert_allclose(
        compensation.to_base(R_base_sensor, hand.force), [0, 5, 0], atol=1e-12
    )


def test_eq6_moment_of_weight_by_hand() -> None:
    # Tool horizontal: sensor z along base +x. CoM 0.1 m out along sensor z, 1 kg.
    R_base_sensor = np.array([[0.0, 0.0, 1.0], [0.0, 1.0, 0.0], [-1.0, 0.0, 0.0]])
    tool = ToolParameters(mass=1.0, com_in_sensor=np.array([0.0, 0.0, 0.1]))
    g = compensation.tool_gravity_wrench_in_sensor(R_base_sensor, tool)
    # Weight in the sensor frame: R^T (0, 0, -9.81) = (9.81, 0, 0).
    np.testing.assert_allclose(g.force, [9.81, 0.0, 0.0], atol=1e-12)
    # mu = [c]x w = (0, 0, 0.1) x (9.81, 0, 0) = (0, 0.981, 0).
    np.testing.assert_allclose(g.torque, [0.0, 0.981, 0.0], atol=1e-12)


def test_bias_is_removed() -> None:
    tool = ToolParameters(
        mass=1.0,
        com_in_sensor=np.zeros(3),
        force_bias=np.array([1.0, 2.0, 3.0]),
        torque_bias=np.array([0.1, 0.2, 0.3]),
    )
    R = np.eye(3)
    measured = compensation.tool_gravity_wrench_in_sensor(R, tool)
    measured = Wrench(measured.force + tool.force_bias, measured.torque + tool.torque_bias)
    hand = compensation.hand_wrench_in_sensor(measured, R, tool)
    np.testing.assert_allclose(hand.as_array(), 0.0, atol=1e-12)


@given(rotations, st.floats(0.1, 10.0), vec3, vec3, vec3)
def test_static_tool_compensates_exactly_in_any_pose(R, mass, com, f0, t0) -> None:
    tool = ToolParameters(mass=mass, com_in_sensor=0.2 * com, force_bias=f0, torque_bias=t0)
    gravity = compensation.tool_gravity_wrench_in_sensor(R, tool)
    measured = Wrench(gravity.force + f0, gravity.torque + t0)
    hand = compensation.hand_wrench_in_sensor(measured, R, tool)
    np.testing.assert_allclose(hand.as_array(), 0.0, atol=1e-9)


@given(rotations, st.floats(0.1, 10.0), vec3, vec3, vec3)
def test_hand_force_is_recovered_in_any_pose(R, mass, com, f_hand_base, grip) -> None:
    """A hand force at a grip point is recovered exactly: force, and moment about the sensor."""
    tool = ToolParameters(mass=mass, com_in_sensor=0.2 * com)
    f_sensor = R.T @ (10.0 * f_hand_base)
    r = 0.2 * grip
    gravity = compensation.tool_gravity_wrench_in_sensor(R, tool)
    measured = Wrench(gravity.force + f_sensor, gravity.torque + np.cross(r, f_sensor))
    hand = compensation.hand_wrench_in_sensor(measured, R, tool)
    np.testing.assert_allclose(R @ hand.force, 10.0 * f_hand_base, atol=1e-9)
    np.testing.assert_allclose(hand.torque, np.cross(r, f_sensor), atol=1e-9)


@given(rotations, vec3)
def test_weight_magnitude_is_pose_invariant(R, axis) -> None:
    tool = ToolParameters(mass=1.5, com_in_sensor=np.array([0.01, 0.02, 0.05]))
    w = compensation.tool_weight_in_sensor(exp_so3(axis) @ R, tool)
    np.testing.assert_allclose(np.linalg.norm(w), 1.5 * 9.81, rtol=1e-12)
