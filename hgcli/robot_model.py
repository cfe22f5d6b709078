"""The robot model file: where it is, and the limits it states."""

from __future__ import annotations

import xml.etree.ElementTree as ET
from dataclasses import dataclass
from importlib import resources
from pathlib import Path

import numpy as np
from numpy.typing import NDArray

from hgcli.errors import KinematicsError

JOINT_NAMES = ("A1", "A2", "A3", "A4", "A5", "A6", "A7")


def default_model_path() -> Path:
    """The iiwa 7 R800 MJCF shipped with hgcli (MuJoCo and Pinocchio both load it)."""
    return Path(str(resources.files("hgcli") / "models" / "iiwa7.xml"))


@dataclass(frozen=True)
class JointLimits:
    """Joint limits of the arm, in joint order.

    Attributes:
        q_min, q_max: range [rad]. qdot_max: speed [rad/s]. tau_max: torque [N·m].
    """

    q_min: NDArray[np.float64]
    q_max: NDArray[np.float64]
    qdot_max: NDArray[np.float64]
    tau_max: NDArray[np.float64]


def read_limits(model_path: Path | None = None) -> JointLimits:
    """Read ranges, speed and torque limits from the MJCF (joints, actuators, custom numeric)."""
    path = model_path or default_model_path()
    try:
        root = ET.parse(path).getroot()
    except (OSError, ET.ParseError) as err:
        raise KinematicsError(f"cannot read robot model {path}: {err}") from err
    joints = {j.get("name"): j for j in root.iter("joint")}
    actuators = {a.get("joint"): a for a in root.iter("position")}
    numeric = {n.get("name"): n for n in root.iter("numeric")}
    try:
        ranges = np.array(
            [[float(v) for v in joints[n].get("range", "").split()] for n in JOINT_NAMES]
        )
        tau = np.array([float(actuators[n].get("forcerange", "").split()[1]) for n in JOINT_NAMES])
        speed = np.array([float(v) for v in numeric["max_joint_speed"].get("data", "").split()])
    except (KeyError, IndexError, ValueError) as err:
        raise KinematicsError(f"robot model {path} lacks joint limits: {err}") from err
    return JointLimits(ranges[:, 0], ranges[:, 1], speed, tau)
