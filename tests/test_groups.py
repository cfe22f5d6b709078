"""Motion groups, eq. (4) and (7)-(11)."""

from __future__ import annotations

import numpy as np
import pytest
from hypothesis import given
from hypothesis import strategies as st

from hgcli.core import groups
from hgcli.core.groups import Rotation
from hgcli.core.spatial import rpy_to_matrix

comp = st.floats(-50.0, 50.0, allow_nan=False)
vec3 = st.tuples(comp, comp, comp).map(np.array)
rotations = st.tuples(
    st.floats(-np.pi, np.pi), st.floats(-np.pi, np.pi), st.floats(-np.pi, np.pi)
).map(lambda a: rpy_to_matrix(np.array(a)))


@pytest.mark.parametrize(
    ("f", "axis", "expected"),
    [
        ([3.0, 1.0, -2.0], 0, [3.0, 0.0, 0.0]),  # a = 1: |fx| > |fy| and |fx| > |fz|
        ([0.5, -4.0, 2.0], 1, [0.0, -4.0, 0.0]),  # b = 1
        ([1.0, 1.0, -7.0], 2, [0.0, 0.0, -7.0]),  # c = 1
        ([2.0, 2.0, 1.0], -1, [0.0, 0.0, 0.0]),  # a tie: no condition of the table holds
    ],
)
def test_eq4_table(f, axis, expected) -> None:
    cmd = groups.select_translation(np.array(f))
    assert cmd.axis == axis
    np.testing.assert_array_equal(cmd.force, expected)


def test_eq7_to_10_by_hand() -> None:
    # Sensor frame rotated pi about x: x_e = x_b, y_e = -y_b, z_e = -z_b.
    R = np.diag([1.0, -1.0, -1.0])
    m_e = np.array([0.3, 0.4, 1.2])
    m_xy, m_z = groups.split_moment(m_e, R)
    np.testing.assert_allclose(m_xy, [0.3, -0.4, 0.0])  # R (0.3, 0.4, 0)
    np.testing.assert_allclose(m_z, [0.0, 0.0, -1.2])  # R (0, 0, 1.2)


def test_eq11_picks_the_larger() -> None:
    big, small = np.array([0.0, 0.0, 1.0]), np.array([0.2, 0.1, 0.0])
    assert groups.select_rotation(small, big).group is Rotation.SPIN
    assert groups.select_rotation(big, small).group is Rotation.TILT
    assert groups.select_rotation(big, big).group is Rotation.NONE


@given(vec3)
def test_only_one_translation_axis(f) -> None:
    cmd = groups.select_translation(f)
    assert np.count_nonzero(cmd.force) <= 1
    if cmd.axis >= 0:
        assert abs(cmd.force[cmd.axis]) == np.max(np.abs(f))


@given(vec3, rotations)
def test_split_is_a_partition_orthogonal_to_tool_axis(m_e, R) -> None:
    m_xy, m_z = groups.split_moment(m_e, R)
    np.testing.assert_allclose(m_xy + m_z, R @ m_e, atol=1e-9)
    # The tilt moment is perpendicular to the tool axis, the spin moment along it.
    assert abs(np.dot(m_xy, R[:, 2])) < 1e-9
    np.testing.assert_allclose(np.cross(m_z, R[:, 2]), 0.0, atol=1e-9)


@given(vec3, rotations)
def test_only_one_rotation_group(m_e, R) -> None:
    m_xy, m_z = groups.split_moment(m_e, R)
    cmd = groups.select_rotation(m_xy, m_z)
    if cmd.group is Rotation.TILT:
        np.testing.assert_array_equal(cmd.moment, m_xy)
    elif cmd.group is Rotation.SPIN:
        np.testing.assert_array_equal(cmd.moment, m_z)
    else:
        np.testing.assert_array_equal(cmd.moment, 0.0)


def test_hysteresis_keeps_the_axis_until_a_rival_is_clearly_larger() -> None:
    cmd = groups.select_translation(np.array([5.0, 5.2, 0.0]), previous_axis=0, hysteresis=0.15)
    assert cmd.axis == 0  # 5.2 < 1.15 * 5.0
    cmd = groups.select_translation(np.array([5.0, 6.0, 0.0]), previous_axis=0, hysteresis=0.15)
    assert cmd.axis == 1
    rot = groups.select_rotation(np.array([1.0, 0, 0]), np.array([0, 0, 1.1]), Rotation.TILT, 0.15)
    assert rot.group is Rotation.TILT
