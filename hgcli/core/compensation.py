"""Tool gravity compensation: the operator's hand wrench from the F/T measurement.

Implements the paper's eq. (1)-(3) and (5)-(6), extended by the sensor bias (f0, tau0) of
``docs/calibration.md``. Sign convention (the one every wrench source of hgcli delivers): the
sensor reports the wrench that the tool exerts on the sensor, in the sensor frame, moment about
the sensor origin. A tool of mass m at rest therefore reads f = m g_s + f0 with
g_s = R_base_sensor^T g_base, and tau = c x (m g_s) + tau0. The paper's weight ``w`` is the signed
z component m * g_z of the weight in the base frame (g_z = -9.81 m/s^2).
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

from hgcli.core.spatial import Mat3, Vec3, Wrench, cross

STANDARD_GRAVITY = np.array([0.0, 0.0, -9.81])


@dataclass(frozen=True)
class ToolParameters:
    """What the compensation needs to know about the tool.

    Attributes:
        mass: tool mass below the sensor [kg].
        com_in_sensor: centre of mass in the sensor frame [m] (the paper's x_c, y_c, z_c).
        force_bias: sensor force offset f0 [N], sensor frame.
        torque_bias: sensor torque offset tau0 [N·m], sensor frame.
        gravity_in_base: gravity vector [m/s^2] in the base frame.
    """

    mass: float
    com_in_sensor: Vec3
    force_bias: Vec3 = field(default_factory=lambda: np.zeros(3))
    torque_bias: Vec3 = field(default_factory=lambda: np.zeros(3))
    gravity_in_base: Vec3 = field(default_factory=lambda: STANDARD_GRAVITY.copy())


def tool_weight_in_sensor(R_base_sensor: Mat3, tool: ToolParameters) -> Vec3:
    """The tool's weight in the sensor frame [N]: R_b^e [0 0 w]^T of eq. (1), with eq. (2).

    R_b^e = (R_e^b)^T (eq. (2)), where R_e^b = ``R_base_sensor`` comes from forward kinematics.
    """
    return R_base_sensor.T @ (tool.mass * tool.gravity_in_base)


def tool_gravity_wrench_in_sensor(R_base_sensor: Mat3, tool: ToolParameters) -> Wrench:
    """The wrench the resting tool exerts on the sensor, without bias [N, N·m].

    The force is the weight (eq. (1)); the moment is mu^e = [c]x R_b^e [0 0 w]^T (eq. (6)).
    """
    weight = tool_weight_in_sensor(R_base_sensor, tool)
    return Wrench(weight, cross(tool.com_in_sensor, weight))


def hand_wrench_in_sensor(
    measured_in_sensor: Wrench, R_base_sensor: Mat3, tool: ToolParameters
) -> Wrench:
    """The operator's hand wrench in the sensor frame: eq. (1) and eq. (5), minus the bias.

    f^e = u^e - f0 - R_b^e [0 0 w]^T   (eq. (1))
    m^e = tau^e - tau0 - mu^e          (eq. (5), mu^e from eq. (6))

    Args:
        measured_in_sensor: the raw F/T reading u^e, tau^e [N, N·m].
        R_base_sensor: orientation of the sensor frame in the base frame, R_e^b.
        tool: mass, centre of mass and bias.

    Returns:
        The hand wrench in the sensor frame, moment about the sensor origin.
    """
    gravity = tool_gravity_wrench_in_sensor(R_base_sensor, tool)
    return Wrench(
        measured_in_sensor.force - tool.force_bias - gravity.force,
        measured_in_sensor.torque - tool.torque_bias - gravity.torque,
    )


def to_base(R_base_sensor: Mat3, vector_in_sensor: Vec3) -> Vec3:
    """Eq. (3), (8), (10): a vector of the sensor frame expressed in the base frame."""
    return R_base_sensor @ vector_in_sensor
