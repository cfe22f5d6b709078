"""The joint-torque wrench source: w = (J^T)^+ (tau_ext - joint_torque_bias), the offsets the
tool file's calibration identified; a bias for another robot is refused in one line."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest

from hgcli.config import ToolConfig
from hgcli.core.snapshot import KinematicsSnapshot
from hgcli.errors import ConfigError
from hgcli.plugin_api import PluginContext, RobotState
from hgcli.robot_model import read_robot_model
from plugins.hg_jointtorque.source import JointTorqueConfig, JointTorqueWrenchSource

RNG = np.random.default_rng(3)
J = RNG.normal(size=(6, 7))
KIN = KinematicsSnapshot(np.zeros(7), np.array([0.0, 0.0, 1.0]), np.eye(3),
                         np.array([0.0, 0.0, 1.0]), np.eye(3), J)
WRENCH = np.array([3.0, -2.0, 5.0, 0.2, -0.1, 0.3])
BIAS = np.array([0.3, -0.5, 0.2, 0.4, -0.1, 0.15, -0.05])


class _Robot:
    robot_model = read_robot_model()


def source(bias: list[float] | None) -> JointTorqueWrenchSource:
    tool = ToolConfig(mass=1.0, com=[0.0, 0.0, 0.05], joint_torque_bias=bias)
    src = JointTorqueWrenchSource(JointTorqueConfig(cutoff_hz=1e6),
                                  PluginContext(tool=tool, period=0.001))
    src.bind(_Robot())  # type: ignore[arg-type]
    return src


def read(src: JointTorqueWrenchSource, tau: np.ndarray) -> np.ndarray:
    state = RobotState(0.0, np.zeros(7), tau, tau)
    return src.read(state, KIN).wrench.as_array()


def test_the_identified_offsets_are_subtracted() -> None:
    tau = J.T @ WRENCH + BIAS
    np.testing.assert_allclose(read(source(BIAS.tolist()), tau), WRENCH, atol=1e-9)
    # without them the offsets show in the wrench (negative control)
    assert np.abs(read(source(None), tau) - WRENCH).max() > 0.05


def test_a_bias_for_another_robot_is_refused_in_one_line() -> None:
    with pytest.raises(ConfigError) as err:
        source([0.1] * 6)
    assert "joint_torque_bias: 6 values for a robot of 7 joints" in str(err.value)
    assert "\n" not in str(err.value)


def test_a_non_finite_bias_is_refused_by_the_tool_file(tmp_path: Path) -> None:
    with pytest.raises(ValueError, match="finite"):
        ToolConfig(mass=1.0, com=[0.0, 0.0, 0.05], joint_torque_bias=[float("nan")] * 7)
