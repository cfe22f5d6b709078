"""Configuration models (pydantic, ``extra="forbid"``) and their loading with one-line errors.

Files are TOML. Every error names the file and the field: ``configs/tools/x.toml: mass: Input
should be greater than 0``.
"""

from __future__ import annotations

import math
import tomllib
from pathlib import Path
from typing import Annotated, Any, Literal, TypeVar

import numpy as np
from pydantic import BaseModel, ConfigDict, Field, ValidationError, field_validator

from hgcli.core.spatial import rpy_to_matrix
from hgcli.errors import ConfigError

M = TypeVar("M", bound=BaseModel)

Vec3 = Annotated[list[float], Field(min_length=3, max_length=3)]


class Strict(BaseModel):
    """Base of every config model: unknown fields are errors, values must be finite."""

    model_config = ConfigDict(extra="forbid", frozen=True)

    @field_validator("*", mode="after")
    @classmethod
    def _finite(cls, value: Any) -> Any:
        values = value if isinstance(value, list) else [value]
        for v in values:
            if isinstance(v, float) and not math.isfinite(v):
                raise ValueError("must be finite")
        return value


class Pose(Strict):
    """A pose relative to a parent frame: position [m] and roll, pitch, yaw [deg]."""

    position: Vec3 = [0.0, 0.0, 0.0]
    rpy_deg: Vec3 = [0.0, 0.0, 0.0]

    def matrix(self) -> np.ndarray:
        T = np.eye(4)
        T[:3, :3] = rpy_to_matrix(np.deg2rad(self.rpy_deg))
        T[:3, 3] = self.position
        return T


class ToolConfig(Strict):
    """A tool on the flange: what `hg calibrate` identifies and `hg guide` compensates.

    Frames: the sensor frame is given relative to the flange; the centre of mass and the biases
    in the sensor frame; TCP and grip point relative to the flange.
    """

    name: str = "tool"
    mass: float = Field(gt=0.0, le=50.0, description="tool mass below the sensor [kg]")
    com: Vec3 = Field(description="centre of mass in the sensor frame [m]")
    force_bias: Vec3 = [0.0, 0.0, 0.0]
    torque_bias: Vec3 = [0.0, 0.0, 0.0]
    inertia: Vec3 = Field(
        default=[1e-3, 1e-3, 1e-3],
        description="principal inertia about the CoM [kg m^2], simulation only",
    )
    sensor: Pose = Pose()
    tcp: Pose = Pose(position=[0.0, 0.0, 0.1])
    grip: Vec3 = Field(default=[0.0, 0.0, 0.05], description="grip point in the flange frame [m]")
    calibration: dict[str, Any] | None = None

    @field_validator("inertia")
    @classmethod
    def _positive_inertia(cls, value: list[float]) -> list[float]:
        if min(value) <= 0.0:
            raise ValueError("principal inertias must be > 0")
        return value

    def grip_in_sensor(self) -> np.ndarray:
        T = self.sensor.matrix()
        return T[:3, :3].T @ (np.asarray(self.grip) - T[:3, 3])


class DeadbandConfig(Strict):
    threshold: float = Field(ge=0.0)
    damping: float = Field(gt=0.0)


class LimitsConfig(Strict):
    max_tcp_speed: float = Field(0.25, gt=0.0, le=1.0, description="[m/s]")
    max_tcp_angular_speed: float = Field(1.0, gt=0.0, le=5.0, description="[rad/s]")
    max_linear_acceleration: float = Field(1.0, gt=0.0, description="[m/s^2]")
    max_angular_acceleration: float = Field(4.0, gt=0.0, description="[rad/s^2]")
    soft_margin_deg: float = Field(10.0, ge=0.0)
    hard_margin_deg: float = Field(2.0, ge=0.0)
    sigma_threshold: float = Field(0.04, ge=0.0, description="damping starts below this sigma_min")
    max_damping: float = Field(0.04, ge=0.0)
    sigma_slow: float = Field(0.08, ge=0.0, description="motion into a singularity slows here")
    sigma_stop: float = Field(0.03, ge=0.0, description="and stops here")


class HoldConfig(Strict):
    """Pose hold: feedback to the reference pose (0 gives the paper's open-loop integration)."""

    gain_linear: float = Field(30.0, ge=0.0, le=500.0, description="[1/s]")
    gain_angular: float = Field(30.0, ge=0.0, le=500.0, description="[1/s]")
    feedback: Literal["measured", "commanded"] = "measured"
    deflection_feedforward: bool = True
    joint_stiffness: float = Field(1.0e4, gt=0.0, description="[N m/rad], for the feed-forward")
    feedforward_cutoff_hz: float = Field(
        2.0, gt=0.0, le=50.0, description="low-pass while guided [Hz]"
    )
    feedforward_rest_cutoff_hz: float = Field(
        0.2, gt=0.0, le=50.0, description="low-pass while nothing moves [Hz]"
    )


class AxisLockConfig(Strict):
    """Which axes may move: x, y, z, rx, ry, rz in the base, the tool or a user frame."""

    frame: Literal["base", "tool", "user"] = "base"
    free: list[Literal["x", "y", "z", "rx", "ry", "rz"]] = ["x", "y", "z", "rx", "ry", "rz"]
    user_rpy_deg: Vec3 = Field(
        default=[0.0, 0.0, 0.0], description="orientation of the user frame in the base frame"
    )

    def mask(self) -> np.ndarray:
        return np.array([1.0 if a in self.free else 0.0 for a in ("x", "y", "z", "rx", "ry", "rz")])


class RedundancyConfig(Strict):
    """The null-space task of the 7th joint: keep the posture, stay away from joint limits."""

    gain: float = Field(2.0, ge=0.0, le=50.0, description="[1/s]; 0 = off")


class WatchdogConfig(Strict):
    """Conditions that make the robot hold and the run stop."""

    stale_wrench_s: float = Field(0.02, gt=0.0, description="newest wrench older than this [s]")
    stale_state_ticks: int = Field(5, ge=1, description="robot time not advancing for N ticks")
    max_hand_force: float = Field(150.0, gt=0.0, description="collision threshold [N]")
    max_hand_torque: float = Field(20.0, gt=0.0, description="collision threshold [N m]")


class GuideConfig(Strict):
    """The hand-guiding control law's parameters (eq. (18)-(19) and beyond)."""

    rate_hz: float = Field(1000.0, gt=10.0, le=5000.0)
    mode: Literal["precision", "exclusive", "free"] = "precision"
    hysteresis: float = Field(0.15, ge=0.0, le=2.0)
    switch_dwell_s: float = Field(
        0.05, ge=0.0, le=1.0, description="a rival axis or group must win this long [s]"
    )
    translation: DeadbandConfig = DeadbandConfig(threshold=3.0, damping=200.0)
    rotation: DeadbandConfig = DeadbandConfig(threshold=0.4, damping=2.0)
    limits: LimitsConfig = LimitsConfig()
    hold: HoldConfig = HoldConfig()
    axes: AxisLockConfig = AxisLockConfig()
    redundancy: RedundancyConfig = RedundancyConfig()
    watchdog: WatchdogConfig = WatchdogConfig()


def format_validation_error(err: ValidationError) -> list[str]:
    lines = []
    for e in err.errors():
        where = ".".join(str(p) for p in e["loc"]) or "(root)"
        msg = e["msg"]
        if e["type"] == "extra_forbidden":
            msg = "unknown field"
        lines.append(f"{where}: {msg}")
    return lines


def validate(model: type[M], data: dict[str, Any], source: str) -> M:
    """Validate ``data`` as ``model``; errors become one :class:`ConfigError` line."""
    try:
        return model.model_validate(data)
    except ValidationError as err:
        raise ConfigError(source, format_validation_error(err)) from err


def read_toml(path: Path) -> dict[str, Any]:
    try:
        with open(path, "rb") as fh:
            return tomllib.load(fh)
    except FileNotFoundError as err:
        raise ConfigError(str(path), ["file not found"]) from err
    except OSError as err:
        raise ConfigError(str(path), [f"cannot read: {err.strerror}"]) from err
    except tomllib.TOMLDecodeError as err:
        raise ConfigError(str(path), [f"not valid TOML: {err}"]) from err


def load(model: type[M], path: Path) -> M:
    """Read and validate a TOML file."""
    return validate(model, read_toml(path), str(path))


def configs_dir() -> Path:
    """The ``configs/`` folder of the project (beside the package in a source checkout)."""
    return Path(__file__).resolve().parent.parent / "configs"


def resolve(kind: str, name_or_path: str) -> Path:
    """A config given by file path, or by name under ``configs/<kind>/``."""
    p = Path(name_or_path)
    if p.suffix == ".toml" or p.exists():
        return p
    candidate = configs_dir() / kind / f"{name_or_path}.toml"
    if candidate.exists():
        return candidate
    available = sorted(f.stem for f in (configs_dir() / kind).glob("*.toml"))
    raise ConfigError(
        name_or_path,
        [f"no such {kind[:-1]} file or name; available: {', '.join(available) or 'none'}"],
    )
