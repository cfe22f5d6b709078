"""The one robot model file, loaded by MuJoCo and by Pinocchio: they agree; Jacobians are right."""

from __future__ import annotations

import mujoco
import numpy as np
import pytest

from hgcli.kinematics import Kinematics
from hgcli.robot_model import default_model_path, read_limits


@pytest.fixture(scope="module")
def mj():
    model = mujoco.MjModel.from_xml_path(str(default_model_path()))
    return model, mujoco.MjData(model)


def _random_q(rng, limits):
    return rng.uniform(limits.q_min, limits.q_max)


def test_mujoco_and_pinocchio_agree_on_flange_pose_and_jacobian(mj) -> None:
    model, data = mj
    kin = Kinematics()
    site = mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_SITE, "flange")
    rng = np.random.default_rng(1)
    limits = read_limits()
    for _ in range(50):
        q = _random_q(rng, limits)
        data.qpos[:] = q
        mujoco.mj_forward(model, data)
        T, J = kin.flange(q)
        np.testing.assert_allclose(T[:3, 3], data.site_xpos[site], atol=1e-12)
        np.testing.assert_allclose(T[:3, :3], data.site_xmat[site].reshape(3, 3), atol=1e-12)
        jacp, jacr = np.zeros((3, 7)), np.zeros((3, 7))
        mujoco.mj_jacSite(model, data, jacp, jacr, site)
        np.testing.assert_allclose(J[:3], jacp, atol=1e-12)
        np.testing.assert_allclose(J[3:], jacr, atol=1e-12)


def test_straight_up_at_zero() -> None:
    T, _ = Kinematics().flange(np.zeros(7))
    np.testing.assert_allclose(T[:3, 3], [0.0, 0.0, 1.266], atol=1e-12)
    np.testing.assert_allclose(T[:3, :3], np.eye(3), atol=1e-12)


def test_kuka_joint_signs() -> None:
    """Axes at q = 0 from the DH table: A1 +z, A2 +y, A3 +z, A4 -y, A5 +z, A6 +y, A7 +z."""
    _, J = Kinematics().flange(np.zeros(7))
    axes = J[3:].T
    expected = [[0, 0, 1], [0, 1, 0], [0, 0, 1], [0, -1, 0], [0, 0, 1], [0, 1, 0], [0, 0, 1]]
    np.testing.assert_allclose(axes, expected, atol=1e-12)
    # A2 positive tilts the arm towards +x.
    T, _ = Kinematics().flange(np.array([0, 0.1, 0, 0, 0, 0, 0.0]))
    assert T[0, 3] > 0


def test_tcp_jacobian_by_finite_differences(tool) -> None:
    kin = Kinematics(T_flange_tcp=tool.tcp.matrix(), T_flange_sensor=tool.sensor.matrix())
    rng = np.random.default_rng(2)
    limits = read_limits()
    eps = 1e-7
    for _ in range(10):
        q = _random_q(rng, limits) * 0.8
        s0 = kin.compute(q)
        J_fd = np.zeros((6, 7))
        for i in range(7):
            dq = np.zeros(7)
            dq[i] = eps
            s1 = kin.compute(q + dq)
            J_fd[:3, i] = (s1.p_base_tcp - s0.p_base_tcp) / eps
            dR = s1.R_base_tcp @ s0.R_base_tcp.T
            J_fd[3:, i] = np.array(
                [dR[2, 1] - dR[1, 2], dR[0, 2] - dR[2, 0], dR[1, 0] - dR[0, 1]]
            ) / (2 * eps)
        np.testing.assert_allclose(s0.J_base_tcp, J_fd, atol=1e-5)


def test_limits_from_the_model() -> None:
    lim = read_limits()
    np.testing.assert_allclose(
        np.degrees(lim.q_max), [170, 120, 170, 120, 170, 120, 175], atol=1e-3
    )
    np.testing.assert_allclose(
        np.degrees(lim.qdot_max), [98, 98, 100, 130, 140, 180, 180], atol=1e-3
    )
    np.testing.assert_allclose(lim.tau_max, [176, 176, 110, 110, 110, 40, 40])
