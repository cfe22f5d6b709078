"""hgcli's public plugin API: everything a robot driver, a wrench source or a plugin command
imports from hgcli, and nothing else.

A plugin imports this module only (``from hgcli import api`` or ``from hgcli.api import ...``);
``tests/test_plugin_rules.py`` enforces it for the built-in plugins, so any of them could become
its own distribution. ``docs/plugins.md`` has a worked example of each plugin kind.

What is here:

- the plugin base classes and the values that cross their interface: :class:`RobotDriver`,
  :class:`WrenchSource`, :class:`RobotState`, :class:`WrenchSample`, :class:`PluginContext`,
  :class:`NoOptions`;
- configuration: :class:`Strict` (the base of every options model: unknown fields and
  non-finite values are errors), :data:`Vec3`, :class:`Pose`, :class:`ToolConfig` and
  :func:`load_tool`, :func:`load_config`, :func:`read_toml`, :func:`validate`,
  :func:`resolve_config` (a config file by path, or by name: ``scenarios``/``paper``);
- the robot model description: :class:`RobotModel`, :class:`JointLimits`,
  :func:`read_robot_model`, :func:`model_path_for`, :func:`shipped_model_path`;
- spatial helpers (pure numpy): :class:`Wrench`, :class:`Twist`, :func:`cross`, :func:`norm`,
  :func:`skew`, :func:`exp_so3`, :func:`log_so3`, :func:`rpy_to_matrix`,
  :func:`matrix_to_quat_wxyz`, :func:`quat_wxyz_to_matrix`, :func:`shift_moment`,
  :func:`rotate_wrench`;
- the tool model: :class:`ToolParameters`, :func:`tool_gravity_wrench_in_sensor`
  (eq. (1)-(3) of the paper), and :class:`KinematicsSnapshot` (what a wrench source receives);
- errors: :class:`HgError` and its subclasses a plugin raises;
- :func:`load_robot` and :func:`load_wrench_source`: another installed plugin by name, through
  the registry (a plugin never imports another plugin's modules);
- :func:`compiled_joint_torque`: the `joint-torque` source's estimate compiled (a kernel of
  :mod:`hgcli.core.fused` with its parameters and scratch), used where the run's engine is
  compiled (``PluginContext.engine``).
"""

from __future__ import annotations

from typing import TYPE_CHECKING, Any

import numpy as np

from hgcli.config import (
    Pose,
    Strict,
    ToolConfig,
    Vec3,
    load_tool,
    read_toml,
    validate,
)
from hgcli.config import load as load_config
from hgcli.config import resolve as resolve_config
from hgcli.core.compensation import ToolParameters, tool_gravity_wrench_in_sensor
from hgcli.core.snapshot import KinematicsSnapshot
from hgcli.core.spatial import (
    Mat3,
    Twist,
    Wrench,
    cross,
    exp_so3,
    log_so3,
    matrix_to_quat_wxyz,
    norm,
    quat_wxyz_to_matrix,
    rotate_wrench,
    rpy_to_matrix,
    shift_moment,
    skew,
)
from hgcli.errors import (
    ConfigError,
    DriverError,
    HgError,
    NonFiniteSampleError,
    SessionEndedError,
    WrenchSourceError,
)
from hgcli.plugin_api import (
    NoOptions,
    PluginContext,
    RobotDriver,
    RobotState,
    Truth,
    WrenchSample,
    WrenchSource,
)
from hgcli.robot_model import (
    JointLimits,
    RobotModel,
    model_path_for,
    read_robot_model,
    shipped_model_path,
)

if TYPE_CHECKING:
    from hgcli.compiled import JointTorqueEstimate

__all__ = [
    "ConfigError",
    "DriverError",
    "HgError",
    "JointLimits",
    "KinematicsSnapshot",
    "Mat3",
    "NoOptions",
    "NonFiniteSampleError",
    "PluginContext",
    "Pose",
    "RobotDriver",
    "RobotModel",
    "RobotState",
    "SessionEndedError",
    "Strict",
    "ToolConfig",
    "ToolParameters",
    "Truth",
    "Twist",
    "Vec3",
    "Wrench",
    "WrenchSample",
    "WrenchSource",
    "WrenchSourceError",
    "compiled_joint_torque",
    "cross",
    "exp_so3",
    "load_config",
    "load_robot",
    "load_tool",
    "load_wrench_source",
    "log_so3",
    "matrix_to_quat_wxyz",
    "model_path_for",
    "norm",
    "quat_wxyz_to_matrix",
    "read_robot_model",
    "read_toml",
    "resolve_config",
    "rotate_wrench",
    "rpy_to_matrix",
    "shift_moment",
    "shipped_model_path",
    "skew",
    "tool_gravity_wrench_in_sensor",
    "validate",
]


def load_robot(name: str, options: dict[str, Any], context: PluginContext) -> RobotDriver:
    """Construct (not open) the installed robot driver ``name`` with validated ``options``."""
    from hgcli import registry

    cls = registry.load("robot", name)
    return cls.from_options(options, context)  # type: ignore[no-any-return]


def load_wrench_source(name: str, options: dict[str, Any], context: PluginContext) -> WrenchSource:
    """Construct (not open) the installed wrench source ``name`` with validated ``options``."""
    from hgcli import registry

    cls = registry.load("wrench", name)
    return cls.from_options(options, context)  # type: ignore[no-any-return]


def compiled_joint_torque(
    n: int, sigma_cutoff: float, alpha: float, bias: np.ndarray | None = None
) -> JointTorqueEstimate:
    """The `joint-torque` estimate w = (J^T)^+ (tau - bias), moved to the sensor frame and
    low-passed, compiled (``fused.joint_torque_kernel``; loaded from the disk cache, compiled
    into it first once per machine): a :class:`hgcli.compiled.JointTorqueEstimate` for ``n``
    joints. Call it with float64 arrays of the right sizes, which it does not check. Imports
    numba: call it only where ``PluginContext.engine`` is ``"compiled"``."""
    from hgcli import compiled

    return compiled.JointTorqueEstimate(n, sigma_cutoff, alpha, bias)
