"""The robot in the viewer: geometry from the MJCF, bodies posed by Pinocchio like MuJoCo does,
the batched rotation helpers, the motion-group names."""

from __future__ import annotations

import mujoco
import numpy as np
from hypothesis import given
from hypothesis import strategies as st

from hgcli.core.groups import NO_AXIS, Rotation
from hgcli.core.spatial import exp_so3, matrix_to_quat_wxyz
from hgcli.kinematics import Kinematics
from hgcli.robot_model import default_model_path, read_limits
from hgcli.viz import robot, scene
from hgcli.viz.frames import matrices_to_xyzw, multiply_xyzw, rotate_xyzw, wxyz_to_xyzw

vec3 = st.lists(st.floats(-3.0, 3.0), min_size=3, max_size=3).map(np.array)


def test_geometry_has_every_link_with_primitives(tool) -> None:
    geometry = robot.with_tool(robot.read_geometry(), tool)
    names = robot.body_names(geometry)
    assert names == [f"link{i}" for i in range(8)] + ["tool"]
    assert all(body.primitives for body in geometry)
    kinds = {p.kind for body in geometry for p in body.primitives}
    assert kinds == {"capsule", "cylinder"}
    tool_body = geometry[-1].primitives[0]
    np.testing.assert_allclose(tool_body.end, tool.tcp.position)


def test_body_poses_match_mujoco() -> None:
    model = mujoco.MjModel.from_xml_path(str(default_model_path()))
    data = mujoco.MjData(model)
    kin = Kinematics()
    limits = read_limits()
    bodies = [f"link{i}" for i in range(8)] + ["tool"]
    rng = np.random.default_rng(3)
    for _ in range(5):
        q = rng.uniform(limits.q_min, limits.q_max)
        data.qpos[:] = q
        mujoco.mj_kinematics(model, data)
        poses = robot.body_poses(kin, q, bodies)[0]
        for b, name in enumerate(bodies):
            bid = mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_BODY, name)
            np.testing.assert_allclose(poses[b][:3, 3], data.xpos[bid], atol=1e-9)
            np.testing.assert_allclose(poses[b][:3, :3], data.xmat[bid].reshape(3, 3), atol=1e-9)


@given(vec3)
def test_z_to_takes_z_to_the_direction(d: np.ndarray) -> None:
    if np.linalg.norm(d) < 1e-3:
        return
    q = robot.z_to(d)
    np.testing.assert_allclose(rotate_xyzw(q, [0.0, 0.0, 1.0])[0], d / np.linalg.norm(d),
                               atol=1e-6)  # 1e-7 near the antiparallel case


@given(vec3, vec3, vec3)
def test_quaternion_helpers_agree_with_matrices(a: np.ndarray, b: np.ndarray,
                                                v: np.ndarray) -> None:
    Ra, Rb = exp_so3(a), exp_so3(b)
    qa, qb = matrices_to_xyzw(np.stack([Ra, Rb]))
    assert np.all(np.isclose(np.linalg.norm([qa, qb], axis=1), 1.0))
    ref = wxyz_to_xyzw(matrix_to_quat_wxyz(Ra))[0]
    assert np.isclose(abs(ref @ qa), 1.0, atol=1e-9)
    np.testing.assert_allclose(rotate_xyzw(qa, v)[0], Ra @ v, atol=1e-9)
    qab = multiply_xyzw(qa, qb)
    np.testing.assert_allclose(rotate_xyzw(qab, v)[0], Ra @ Rb @ v, atol=1e-9)


def test_group_names_and_colours() -> None:
    assert scene.group_name(NO_AXIS, int(Rotation.NONE)) == "hold"
    assert scene.group_name(1, int(Rotation.NONE)) == "translate y"
    assert scene.group_name(NO_AXIS, int(Rotation.SPIN)) == "spin"
    assert scene.group_name(0, int(Rotation.TILT)) == "translate x + tilt"
    groups = scene.all_groups()
    assert len({scene.group_name(a, r) for a, r in groups}) == len(groups) == 12
    assert len({scene.group_color(a, r) for a, r in groups}) == len(groups)
