"""Configuration models (pydantic, ``extra="forbid"``) and their loading with one-line errors.

Files are TOML. Every error names the file and the field: ``configs/tools/x.toml: mass: Input
should be greater than 0``.
"""

from __future__ import annotations

import importlib.util
import math
import os
import stat
import tomllib
import types
import typing
from pathlib import Path
from typing import Annotated, Any, Literal, TypeVar

import numpy as np
from pydantic import (
    BaseModel,
    ConfigDict,
    Field,
    ValidationError,
    ValidationInfo,
    field_validator,
    model_validator,
)

from hgcli.core.compensation import ToolParameters
from hgcli.core.spatial import rpy_to_matrix
from hgcli.errors import ConfigError

M = TypeVar("M", bound=BaseModel)

Vec3 = Annotated[list[float], Field(min_length=3, max_length=3)]


def _accepts_bool(annotation: Any) -> bool:
    """Whether a field's type admits ``true``/``false`` (bool, Any, or a Literal of a bool)."""
    if annotation is bool or annotation is Any:
        return True
    origin = typing.get_origin(annotation)
    args = typing.get_args(annotation)
    if origin is Literal:
        return any(isinstance(a, bool) for a in args)
    if origin is Annotated:
        return _accepts_bool(args[0])
    if origin in (typing.Union, types.UnionType, list, tuple, dict):
        return any(_accepts_bool(a) for a in args)
    return False


def _takes_number(annotation: Any) -> bool:
    """Whether a field's type admits an int or a float somewhere (a list of them included)."""
    if annotation in (int, float):
        return True
    return any(_takes_number(a) for a in typing.get_args(annotation))


def _has_bool(value: Any) -> bool:
    if isinstance(value, bool):
        return True
    return isinstance(value, (list, tuple)) and any(_has_bool(v) for v in value)


class Strict(BaseModel):
    """Base of every config model: unknown fields are errors, values must be finite, and
    ``true``/``false`` is not a number (pydantic would read ``damping = true`` as 1.0)."""

    model_config = ConfigDict(extra="forbid", frozen=True)

    @field_validator("*", mode="before")
    @classmethod
    def _no_bool_numbers(cls, value: Any, info: ValidationInfo) -> Any:
        field = cls.model_fields.get(info.field_name or "")
        if (
            field is not None
            and _has_bool(value)
            and _takes_number(field.annotation)
            and not _accepts_bool(field.annotation)
        ):
            raise ValueError("must be a number, not true or false")
        return value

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

    name: str = Field("tool", max_length=100)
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
    joint_torque_bias: list[float] | None = Field(
        None, min_length=1, max_length=16,
        description="offsets of the robot's external joint torques with this tool, one per "
                    "joint [N·m]; identified by hg calibrate --wrench joint-torque and "
                    "subtracted by the joint-torque source",
    )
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

    def parameters(self) -> ToolParameters:
        """The mass, centre of mass and biases the pure compensation (eq. (1)-(3)) reads."""
        return ToolParameters(
            mass=self.mass,
            com_in_sensor=np.asarray(self.com, dtype=float),
            force_bias=np.asarray(self.force_bias, dtype=float),
            torque_bias=np.asarray(self.torque_bias, dtype=float),
        )


class DeadbandConfig(Strict):
    threshold: float = Field(ge=0.0)
    damping: float = Field(gt=0.0)


class RotationConfig(DeadbandConfig):
    """Eq. (19), and how far off the grip point a push may land before it counts as a twist."""

    grip_uncertainty: float = Field(
        0.0, ge=0.0, le=0.1,
        description="[m]: the rotation dead-band grows by this times the hand force",
    )
    inertia: float = Field(
        0.0, ge=0.0, le=10.0,
        description="i [kg·m²] of eq. (13): the angular velocity lags eq. (19)'s by i / damping",
    )


class LimitsConfig(Strict):
    """Speed caps and margins; the hard bounds are in docs/safety.md."""

    max_tcp_speed: float = Field(0.25, gt=0.0, le=1.0, description="[m/s]")
    max_tcp_angular_speed: float = Field(1.0, gt=0.0, le=5.0, description="[rad/s]")
    # No upper bound: the paper's law has no acceleration bound, and the speed caps hold anyway.
    max_linear_acceleration: float = Field(1.0, gt=0.0, description="[m/s^2]")
    max_angular_acceleration: float = Field(4.0, gt=0.0, description="[rad/s^2]")
    soft_margin_deg: float = Field(10.0, gt=0.0, le=45.0)
    hard_margin_deg: float = Field(2.0, ge=0.5, le=30.0)
    sigma_threshold: float = Field(
        0.04, ge=0.0, le=0.5, description="damping starts below this sigma_min"
    )
    max_damping: float = Field(0.04, ge=0.0, le=0.5)
    sigma_slow: float = Field(
        0.08, ge=0.0, le=0.5, description="motion into a singularity slows here (0: never)"
    )
    sigma_stop: float = Field(0.03, ge=0.0, le=0.5, description="and stops here")

    @model_validator(mode="after")
    def _consistent(self) -> LimitsConfig:
        if self.hard_margin_deg >= self.soft_margin_deg:
            raise ValueError(
                f"hard_margin_deg ({self.hard_margin_deg:g}) must be below soft_margin_deg "
                f"({self.soft_margin_deg:g}): motion slows from the soft margin, stops at the hard"
            )
        if self.sigma_slow > 0.0 and self.sigma_stop >= self.sigma_slow:
            raise ValueError(
                f"sigma_stop ({self.sigma_stop:g}) must be below sigma_slow "
                f"({self.sigma_slow:g}): motion slows from sigma_slow, stops at sigma_stop"
            )
        return self


MIN_JOINT_STIFFNESS = 1.0e3
"""[N·m/rad] the smallest joint-stiffness estimate a guide config accepts."""
MAX_JOINT_STIFFNESS = 1.0e7
"""[N·m/rad] the largest (a rigid joint; the deflection feed-forward is then negligible)."""
MIN_SERVO_STIFFNESS = 50.0
"""[N·m/rad] the softest position servo a guide config accepts (a wrist joint's servo at 20 Hz
is about 500)."""
MAX_SERVO_STIFFNESS = 1.0e9
"""[N·m/rad] the stiffest: a servo without static error (integral action) is written so."""
MAX_SERVO_COULOMB_LAG = 0.01
"""[rad] the largest Coulomb lag of a servo a guide config accepts (0.57 deg: 5 N·m of
friction on the softest servo; the iiwa's wrist is about 0.002)."""
MAX_SERVO_VELOCITY_LAG = 0.2
"""[s] the largest velocity lag (a 1.6 Hz servo, critically damped)."""


class HoldConfig(Strict):
    """Pose hold: feedback to the reference pose (0 gives the paper's open-loop integration)."""

    gain_linear: float = Field(30.0, ge=0.0, le=500.0, description="[1/s]")
    gain_angular: float = Field(30.0, ge=0.0, le=500.0, description="[1/s]")
    feedback: Literal["measured", "commanded"] = "measured"
    deflection_feedforward: bool = True
    joint_stiffness: float | list[float] = Field(
        1.0e4,
        description="[N m/rad], the controller's estimate of each joint's stiffness (one for "
        "all, or one per joint): the deflection feed-forward and the link-side estimate; "
        f"between {MIN_JOINT_STIFFNESS:g} and {MAX_JOINT_STIFFNESS:g}",
    )
    servo_stiffness: float | list[float] | None = Field(
        None,
        description="[N m/rad] the position servo's stiffness against a load on each joint "
        "(one for all, or one per joint; hg calibrate --joint-stiffness identifies it): in "
        "series with joint_stiffness in the deflection feed-forward; none: a servo without "
        f"static error (integral action); between {MIN_SERVO_STIFFNESS:g} and "
        f"{MAX_SERVO_STIFFNESS:g} (the latter: no error)",
    )
    servo_lag_coulomb: float | list[float] | None = Field(
        None,
        description="[rad] how far each joint's position servo stays behind a moving command "
        "by the gears' friction (one for all, or one per joint; hg calibrate --servo-lag "
        "identifies it): fed forward, eq. (S4); none: no servo-lag feed-forward; between 0 "
        f"and {MAX_SERVO_COULOMB_LAG:g}",
    )
    servo_lag_velocity: float | list[float] | None = Field(
        None,
        description="[s] how far it stays behind per unit joint speed (servo damping and "
        "viscous friction); with servo_lag_coulomb; between 0 and "
        f"{MAX_SERVO_VELOCITY_LAG:g}",
    )
    servo_lag_smoothing: float = Field(
        0.02, gt=0.0, le=1.0,
        description="[rad/s] the joint speed over which the Coulomb lag turns sign, "
        "tanh(qdot / smoothing)",
    )
    link_estimate: bool = Field(
        True,
        description="on a robot that measures its joints on the motor side, close the hold "
        "loop on the link side: q_motor + tau / joint_stiffness (hgcli/core/elasticity.py)",
    )

    link_estimate_cutoff_hz: float = Field(
        3.0, gt=0.0, le=100.0,
        description="[Hz] low-pass of the joint torques in the link-side estimate (below the "
        "arm's lowest elastic mode, 5-8 Hz on an iiwa 7 carrying a tool)",
    )
    link_estimate_filter: Literal["first-order", "butterworth"] = Field(
        "butterworth",
        description="that low-pass: butterworth (second order, eq. (E2): it falls at 40 dB "
        "a decade past the cutoff, where the arm's mode stretched out would ring with a "
        "first-order one) or first-order",
    )

    @field_validator("joint_stiffness")
    @classmethod
    def _positive_stiffness(cls, value: float | list[float]) -> float | list[float]:
        values = value if isinstance(value, list) else [value]
        if not values:
            raise ValueError("one value, or one per joint")
        if min(values) < MIN_JOINT_STIFFNESS or max(values) > MAX_JOINT_STIFFNESS:
            raise ValueError(
                f"must be between {MIN_JOINT_STIFFNESS:g} and {MAX_JOINT_STIFFNESS:g} N m/rad "
                "(a cobot joint is about 1e4; a smaller estimate makes the feed-forward huge)"
            )
        return value

    @field_validator("servo_stiffness")
    @classmethod
    def _positive_servo(cls, value: float | list[float] | None) -> float | list[float] | None:
        if value is None:
            return value
        values = value if isinstance(value, list) else [value]
        if not values:
            raise ValueError("one value, or one per joint")
        if not (min(values) >= MIN_SERVO_STIFFNESS and max(values) <= MAX_SERVO_STIFFNESS):
            raise ValueError(
                f"must be between {MIN_SERVO_STIFFNESS:g} and {MAX_SERVO_STIFFNESS:g} N m/rad "
                "(omit it, or write the largest, for a servo with integral action)"
            )
        return value

    @field_validator("servo_lag_coulomb", "servo_lag_velocity")
    @classmethod
    def _servo_lag(
        cls, value: float | list[float] | None, info: ValidationInfo
    ) -> float | list[float] | None:
        if value is None:
            return value
        values = value if isinstance(value, list) else [value]
        top = MAX_SERVO_COULOMB_LAG if info.field_name == "servo_lag_coulomb" else (
            MAX_SERVO_VELOCITY_LAG)
        unit = "rad" if info.field_name == "servo_lag_coulomb" else "s"
        if not values:
            raise ValueError("one value, or one per joint")
        if not (min(values) >= 0.0 and max(values) <= top):
            raise ValueError(f"must be between 0 and {top:g} {unit}")
        return value

    @model_validator(mode="after")
    def _servo_lag_pair(self) -> HoldConfig:
        if (self.servo_lag_coulomb is None) != (self.servo_lag_velocity is None):
            given = "servo_lag_coulomb" if self.servo_lag_velocity is None else (
                "servo_lag_velocity")
            raise ValueError(
                f"{given} without its pair: give servo_lag_coulomb and servo_lag_velocity "
                "together (hg calibrate --servo-lag writes both)"
            )
        return self

    feedforward_cutoff_hz: float = Field(
        2.0, gt=0.0, le=50.0, description="low-pass while guided [Hz]"
    )
    feedforward_rest_cutoff_hz: float = Field(
        0.2, gt=0.0, le=50.0, description="low-pass while nothing moves [Hz]"
    )
    feedforward_hand_force: float = Field(
        0.0, ge=0.0,
        description="[N] while nothing moves, a hand force at or under this is no hand: the "
                    "feed-forward takes the tool's modelled weight only (all of the low-passed "
                    "wrench from twice this on, eq. (F1)); 0: the low-passed wrench always",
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
    """Conditions that make the robot hold and the run stop.

    Each has a hard bound (``le``) that no config can lift: a watchdog set beyond it would be
    switched off in all but name (docs/safety.md).
    """

    stale_wrench_s: float = Field(
        0.02, gt=0.0, le=0.2, description="newest wrench older than this [s]"
    )
    stale_state_ticks: int = Field(
        5, ge=1, le=100, description="robot time not advancing for N ticks"
    )
    max_hand_force: float = Field(150.0, gt=0.0, le=300.0, description="collision threshold [N]")
    max_hand_torque: float = Field(
        20.0, gt=0.0, le=50.0, description="collision threshold [N m]"
    )
    max_following_error_mm: float = Field(
        20.0, gt=0.0, le=50.0,
        description="[mm] the TCP of the command sent and the measured TCP this far apart",
    )
    max_unattended_mm: float = Field(
        50.0, gt=0.0, description="[mm] the tool moved this far under a hand force that does "
        "not vary as a hand's does"
    )
    unattended_window_s: float = Field(
        0.3, gt=0.0, le=5.0, description="[s] window of the hand force's standard deviation"
    )
    unattended_min_std: float = Field(
        0.15, ge=0.0, description="[N] a hand's force varies at least this much; 0: off"
    )


class GuideConfig(Strict):
    """The hand-guiding control law's parameters (eq. (18)-(19) and beyond)."""

    rate_hz: float = Field(1000.0, gt=10.0, le=5000.0)
    mode: Literal["precision", "exclusive", "free"] = "precision"
    engine: Literal["compiled", "numpy"] = Field(
        "compiled",
        description="what computes the control tick: the compiled step (numba) or numpy",
    )
    wrench_cutoff_hz: float = Field(
        0.0, ge=0.0, le=500.0,
        description="[Hz] first-order low-pass of the measured wrench before the control law; "
                    "0: none (the source's own filtering only)",
    )
    hysteresis: float = Field(0.15, ge=0.0, le=2.0)
    switch_dwell_s: float = Field(
        0.05, ge=0.0, le=1.0, description="a rival axis or group must win this long [s]"
    )
    translation: DeadbandConfig = DeadbandConfig(threshold=3.0, damping=200.0)
    rotation: RotationConfig = RotationConfig(threshold=0.4, damping=2.0)
    limits: LimitsConfig = LimitsConfig()
    hold: HoldConfig = HoldConfig()
    axes: AxisLockConfig = AxisLockConfig()
    redundancy: RedundancyConfig = RedundancyConfig()
    watchdog: WatchdogConfig = WatchdogConfig()


def _loc_part(part: object) -> str:
    """A field name as printed: quoted when it is empty or not printable (a TOML key may hold
    a newline), so the error stays one line."""
    text = str(part)
    return text if text and text.isprintable() else repr(text)


def format_validation_error(err: ValidationError, show_input: bool = False) -> list[str]:
    """One ``field: message`` per problem; with ``show_input``, ``field = value: message``."""
    lines = []
    for e in err.errors():
        where = ".".join(_loc_part(p) for p in e["loc"]) or "(root)"
        msg = " ".join(str(e["msg"]).split())
        if e["type"] == "extra_forbidden":
            msg = "unknown field"
        value = e.get("input")
        if show_input and isinstance(value, (str, int, float, bool, list)):
            text = repr(value) if isinstance(value, str) else str(value)
            where = f"{where} = {text[:60]}"
        lines.append(f"{where}: {msg}")
    return lines


def validate(
    model: type[M], data: dict[str, Any], source: str, show_input: bool = False
) -> M:
    """Validate ``data`` as ``model``; errors become one :class:`ConfigError` line.

    ``show_input`` adds the offending value to each problem (for options typed on the command
    line, where the value is not in a file the user can open).
    """
    try:
        return model.model_validate(data)
    except ValidationError as err:
        raise ConfigError(source, format_validation_error(err, show_input)) from err
    except RecursionError as err:
        raise ConfigError(source, ["nested too deeply"]) from err


MAX_CONFIG_BYTES = 1 << 20
"""The largest config file read [bytes]: any real one is a few kB."""


def read_toml(path: Path) -> dict[str, Any]:
    """A TOML file as a dict; anything but a readable regular UTF-8 TOML file of at most
    :data:`MAX_CONFIG_BYTES` is one :class:`ConfigError` line (a FIFO or a device is refused
    before it is opened, so it cannot block or stream forever)."""
    where = str(path)
    try:
        info = os.stat(path)
        if stat.S_ISDIR(info.st_mode):
            raise ConfigError(where, ["is a folder, not a file"])
        if not stat.S_ISREG(info.st_mode):
            raise ConfigError(where, ["not a regular file (a FIFO, a socket or a device)"])
        if info.st_size > MAX_CONFIG_BYTES:
            raise ConfigError(where, [f"{info.st_size} bytes, more than {MAX_CONFIG_BYTES}"])
        with open(path, "rb") as fh:
            data = fh.read(MAX_CONFIG_BYTES + 1)
    except FileNotFoundError as err:
        raise ConfigError(where, ["file not found"]) from err
    except OSError as err:
        raise ConfigError(where, [f"cannot read: {err.strerror}"]) from err
    try:
        return tomllib.loads(data.decode("utf-8"))
    except UnicodeDecodeError as err:
        raise ConfigError(where, [f"not UTF-8 text (byte {err.start})"]) from err
    except tomllib.TOMLDecodeError as err:
        raise ConfigError(where, [f"not valid TOML: {err}"]) from err
    except RecursionError as err:
        raise ConfigError(where, ["not valid TOML: nested too deeply"]) from err
    except ValueError as err:  # e.g. an integer of more than 4300 digits
        raise ConfigError(where, [f"not valid TOML: {str(err)[:120]}"]) from err


def load(model: type[M], path: Path) -> M:
    """Read and validate a TOML file."""
    return validate(model, read_toml(path), str(path))


TOOL_FILE_REQUIRED = ("sensor", "tcp", "grip")
"""What a tool file must state besides ``mass`` and ``com``: a default sensor pose, TCP or
grip point is wrong for any real tool, and a file that lacks them is most likely cut short."""


def load_tool(name_or_path: str) -> ToolConfig:
    """A tool file by path, or a tool by name (``configs/tools/<name>.toml``, see
    :func:`resolve`). The file must state :data:`TOOL_FILE_REQUIRED` as well as the mass and
    the centre of mass (the model's defaults are for tools built in code)."""
    path = resolve("tools", name_or_path)
    data = read_toml(path)
    missing = [f"{key}: missing from the tool file" for key in TOOL_FILE_REQUIRED
               if key not in data]
    try:
        tool = ToolConfig.model_validate(data)
    except ValidationError as err:
        raise ConfigError(str(path), format_validation_error(err) + missing) from err
    except RecursionError as err:
        raise ConfigError(str(path), ["nested too deeply"]) from err
    if missing:
        raise ConfigError(str(path), missing)
    return tool


CONFIG_PATH_ENV = "HG_CONFIG_PATH"
"""Environment variable: folders searched first for a config given by name (``os.pathsep``)."""

CONFIGS_PACKAGE = "hgcli_configs"
"""The package the repository's top-level ``configs/`` folder ships as (data only, no code)."""


def configs_dir() -> Path:
    """The configs shipped with hgcli, the last folder :func:`config_search_path` looks in.

    That is the folder of the ``hgcli_configs`` package: in a wheel, ``site-packages/
    hgcli_configs``; in an editable install, the checkout's ``configs/``. In a checkout that is
    on ``sys.path`` but not installed, the ``configs/`` folder beside the ``hgcli`` package.
    """
    spec = importlib.util.find_spec(CONFIGS_PACKAGE)
    if spec is not None and spec.submodule_search_locations:
        return Path(next(iter(spec.submodule_search_locations)))
    return Path(__file__).resolve().parent.parent / "configs"


def config_search_path() -> list[Path]:
    """The folders a config given by name is looked up in, first match wins.

    1. each folder in the environment variable ``HG_CONFIG_PATH`` (``os.pathsep``-separated,
       ``:`` on POSIX; empty entries are skipped, ``~`` is expanded);
    2. ``configs/`` in the working directory;
    3. the configs shipped with hgcli (:func:`configs_dir`).

    A folder listed twice (the working directory is the checkout of an editable install) is
    kept once, at its first place.
    """
    env = os.environ.get(CONFIG_PATH_ENV, "")
    dirs = [Path(p).expanduser() for p in env.split(os.pathsep) if p]
    dirs += [Path.cwd() / "configs", configs_dir()]
    unique: dict[Path, Path] = {}
    for d in dirs:
        unique.setdefault(d.resolve(), d)
    return list(unique.values())


def find_config(relative: str | Path) -> Path | None:
    """The first ``folder / relative`` that is a file, along :func:`config_search_path`."""
    for folder in config_search_path():
        candidate = folder / relative
        if candidate.is_file():
            return candidate
    return None


def available_configs(kind: str) -> list[str]:
    """The names of the ``<kind>/*.toml`` files across every folder of the search path
    (``kind=""``: the top-level files, such as ``guide``)."""
    names = {f.stem for d in config_search_path() for f in (d / kind).glob("*.toml")}
    return sorted(names)


def guide_config_path(wrench: str) -> Path:
    """The guide config of a wrench source: ``guide-<wrench>.toml``, else ``guide.toml``.

    Each name is looked up along :func:`config_search_path`; the wrench source's own file wins
    over a ``guide.toml`` in an earlier folder: its dead-bands are tuned to that source.
    """
    for name in (f"guide-{wrench}.toml", "guide.toml"):
        found = find_config(name)
        if found is not None:
            return found
    raise config_not_found("guide config", "guide", "")


def merge_tables(base: dict[str, Any], overrides: dict[str, Any]) -> dict[str, Any]:
    """``overrides`` over ``base``, table by table (a nested table replaces only its keys; a
    None value leaves the base's)."""
    out = dict(base)
    for key, value in overrides.items():
        if value is None:
            continue
        if isinstance(value, dict) and isinstance(out.get(key), dict):
            out[key] = merge_tables(out[key], value)
        else:
            out[key] = value
    return out


def config_not_found(what: str, name: str, kind: str) -> ConfigError:
    """The one-line error for a name no folder of the search path has, with what they have."""
    available = ", ".join(available_configs(kind)) or "none"
    searched = os.pathsep.join(str(d) for d in config_search_path())
    return ConfigError(
        name, [f"no such {what} file or name; available: {available} (searched {searched})"]
    )


def resolve(kind: str, name_or_path: str) -> Path:
    """A config given by file path, or by name as ``<kind>/<name>.toml``.

    A path (it ends in ``.toml`` or exists) is taken as is. A name is looked up along
    :func:`config_search_path`: ``HG_CONFIG_PATH``, then ``./configs``, then the configs shipped
    with hgcli. A name none of them has is a :class:`ConfigError` listing the names they have.
    """
    p = Path(name_or_path)
    if p.suffix == ".toml" or p.exists():
        return p
    found = find_config(Path(kind) / f"{name_or_path}.toml")
    if found is None:
        raise config_not_found(kind.removesuffix("s"), name_or_path, kind)
    return found
