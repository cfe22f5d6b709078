"""The two plugin interfaces: a robot driver and a wrench source.

A plugin is a class registered under an entry point (``hgcli.robots`` or
``hgcli.wrench_sources``); see ``hgcli.registry``. Each class declares its pydantic ``Config``
(``extra="forbid"``); the core validates the options against it before constructing the plugin.
The base classes own the life cycle (``with plugin:`` opens and closes it exactly once); plugins
fill the narrow hooks ``_open``, ``_close`` and the abstract methods.
"""

from __future__ import annotations

import logging
from abc import ABC, abstractmethod
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any, ClassVar, Literal, NamedTuple

import numpy as np
from numpy.typing import NDArray
from pydantic import BaseModel, ConfigDict

from hgcli.config import ToolConfig, validate
from hgcli.core.snapshot import KinematicsSnapshot
from hgcli.core.spatial import Wrench
from hgcli.errors import HgError
from hgcli.robot_model import RobotModel, read_robot_model

log = logging.getLogger(__name__)

Array = NDArray[np.float64]


class NoOptions(BaseModel):
    """The config of a plugin without options."""

    model_config = ConfigDict(extra="forbid", frozen=True)


@dataclass(frozen=True)
class PluginContext:
    """What the core tells every plugin about the run.

    Attributes:
        tool: the tool config `hg guide` compensates (the sim uses it for its physics tool
            unless its own config names another).
        period: control period [s].
        seed: seed for any randomness (noise), so runs are reproducible.
        scenario: a scenario file for a simulated operator (sim only), or None.
        output_dir: the run's output folder, or None.
        extras: free-form values a command passes to its plugins.
        engine: the control step's engine, ``"compiled"`` or ``"numpy"`` (the guide config's
            ``engine``): a plugin with a compiled form of its hot path
            (:func:`hgcli.api.compiled_joint_torque`) uses it where ``"compiled"``.
    """

    tool: ToolConfig
    period: float = 0.001
    seed: int = 0
    scenario: Path | None = None
    output_dir: Path | None = None
    extras: dict[str, Any] = field(default_factory=dict)
    engine: str = "numpy"


class Truth(NamedTuple):
    """What only a simulator knows, beside what its robot reports: for evaluation only.

    The control law never receives it; the loop hands it to the sinks (the recording's
    ``true_*`` columns), so precision can be reported as "true (simulation)" and "as the robot
    reports it" side by side.

    Attributes:
        p_base_tcp: the TCP's true position, from the physics [m].
        quat_base_tcp: its true orientation, unit quaternion (w, x, y, z).
        hand_wrench_base: the operator's wrench on the tool, base frame, moment about the
            grip point of the tool config [N, N·m]; None without a simulated operator.
    """

    p_base_tcp: Array
    quat_base_tcp: Array
    hand_wrench_base: Array | None = None


class RobotState(NamedTuple):
    """What a robot reports each control tick.

    Attributes:
        time: the robot's clock [s] (simulated time for the simulation).
        q: measured joint positions [rad].
        tau_measured: measured joint torques [N·m].
        tau_external: external joint torques [N·m]: measured minus the arm's own model,
            tool not included, the generalized forces external wrenches exert on the joints.
        events: names of operator events since the last tick (e.g. "record" from a scenario).
        q_commanded: the joint command the robot is executing (FRI: the ipo position), if known.
        truth: a simulator's ground truth (:class:`Truth`), None for a real robot. Only sinks
            read it, never the control law.
    """

    time: float
    q: Array
    tau_measured: Array
    tau_external: Array
    events: tuple[str, ...] = ()
    q_commanded: Array | None = None
    truth: Truth | None = None


class WrenchSample(NamedTuple):
    """A wrench in the sensor frame (tool on sensor, moment about the sensor origin)."""

    wrench: Wrench
    time: float
    fresh: bool = True  # False when the source repeated its last sample


class _Lifecycle(ABC):  # noqa: B024 - the abstract methods are in the two subclasses
    """Opened/closed state shared by both plugin kinds."""

    name: ClassVar[str] = "?"
    Config: ClassVar[type[BaseModel]] = NoOptions

    def __init__(self, config: BaseModel, context: PluginContext) -> None:
        self.config = config
        self.context = context
        self._opened = False
        self._ended_cleanly: bool | None = None

    @classmethod
    def from_options(cls, options: dict[str, Any], context: PluginContext):  # type: ignore[no-untyped-def]
        """Validate ``options`` against the plugin's ``Config`` and construct it."""
        return cls(validate(cls.Config, options, f"{cls.name} options", show_input=True), context)

    @property
    def is_open(self) -> bool:
        return self._opened

    @property
    def ended_cleanly(self) -> bool | None:
        """None while open or never opened; after close, whether the peer was left as it
        expects (a driver's ``_close`` returns False when it had to abandon its session)."""
        return self._ended_cleanly

    def open(self) -> None:
        if self._opened:
            raise HgError(f"{self.name} is already open")
        self._open()
        self._opened = True
        self._ended_cleanly = None

    def close(self) -> None:
        """Close once; later calls do nothing."""
        if self._opened:
            self._opened = False
            try:
                result = self._close()
            except Exception:
                log.exception("%s: error while closing", self.name)
                result = False
            self._ended_cleanly = result is not False

    def __enter__(self):  # type: ignore[no-untyped-def]
        self.open()
        return self

    def __exit__(self, *exc: object) -> None:
        self.close()

    def _open(self) -> None:  # noqa: B027 - optional hook
        """Connect. Raise an :class:`HgError` subclass on failure."""

    def _close(self) -> bool | None:  # noqa: B027 - optional hook
        """Release everything; must not raise. Return False if the peer was not left cleanly."""
        return None


class RobotDriver(_Lifecycle):
    """A robot that takes joint position commands at a fixed period."""

    #: The MJCF of the arm (kinematics, limits). None: the shipped iiwa 7 R800. A driver may
    #: set it per instance (e.g. from an option naming the model).
    model_path: Path | None = None

    #: Where the reported joint positions are measured: ``link`` (the joint's output, as an
    #: ideal simulation reports it) or ``motor`` (the motor side of an elastic transmission,
    #: as an LBR iiwa reports it; the control law then estimates the link side from the
    #: joint torques, hgcli.core.elasticity).
    joint_sensing: Literal["link", "motor"] = "link"

    @property
    def robot_model(self) -> RobotModel:
        """The arm's model: its file, joint names, limits and number of joints."""
        return read_robot_model(self.model_path)

    @classmethod
    def probe_period(cls, config: BaseModel) -> float | None:
        """The control period [s] the robot sets, if it sets one (a controller that sends at
        its own pace), for a run whose rate was not given; None: the core's rate applies.

        Asked with the validated options before anything is constructed; it may wait for the
        robot and raise :class:`~hgcli.errors.DriverError`. The default sets none.
        """
        return None

    @abstractmethod
    def read(self) -> RobotState:
        """Wait for the next control tick and return the measured state.

        Raises:
            DriverError: the connection was lost or the robot left the commanding state.
        """

    @abstractmethod
    def command(self, q: Array) -> None:
        """Send the joint position command for this tick [rad]."""

    def hold(self, q: Array) -> None:
        """Hold still at the joint command ``q`` [rad] (the last one sent). The default sends it.

        Drivers of real robots keep sending it until closed.
        """
        self.command(q)

    @property
    def finished(self) -> str | None:
        """A reason the robot's own session has ended (e.g. a scenario is over), or None."""
        return None

    @abstractmethod
    def last_state(self) -> RobotState:
        """The state returned by the last :meth:`read` (or the initial one)."""

    def flange_wrench(self) -> WrenchSample:
        """The robot's own flange F/T sensor, if it has one."""
        raise HgError(
            f"robot {self.name!r} has no flange force/torque sensor; "
            "choose another wrench source (hg plugins)"
        )

    def status(self) -> dict[str, Any]:
        """Counters and facts for the run summary."""
        return {}


class WrenchSource(_Lifecycle):
    """Where the wrench at the flange comes from."""

    def bind(self, robot: RobotDriver) -> None:
        """Called once, after both are open, before the first read."""
        self.robot = robot

    @abstractmethod
    def read(self, state: RobotState, kin: KinematicsSnapshot) -> WrenchSample:
        """The newest wrench in the sensor frame of the tool config.

        Args:
            state: this tick's robot state.
            kin: kinematics at the measured joint positions.

        Raises:
            WrenchSourceError: the source stopped, or its sample is not finite.
        """

    def status(self) -> dict[str, Any]:
        return {}
