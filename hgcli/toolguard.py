"""The tool checks of `hg guide` in the loop: hold still and check the tool before guiding, and
stop a motion no hand is causing (the pure decisions are in :mod:`hgcli.core.toolcheck`)."""

from __future__ import annotations

from collections.abc import Callable
from typing import Any

import numpy as np

from hgcli import loop
from hgcli.config import GuideConfig, ToolConfig
from hgcli.core.compensation import hand_wrench_in_sensor
from hgcli.core.snapshot import KinematicsSnapshot
from hgcli.core.toolcheck import RestCheck, UnattendedMotion, check_at_rest
from hgcli.errors import HgError
from hgcli.kinematics import Kinematics
from hgcli.plugin_api import RobotDriver, RobotState, WrenchSample, WrenchSource

#: how long the robot holds still while the tool is checked [s]
PRE_CHECK_S = 0.2


class ToolMismatchError(HgError):
    """The compensated wrench at rest says the tool file does not match the mounted tool."""

    def __init__(self, tool: str, check: RestCheck) -> None:
        self.tool = tool
        self.check = check
        super().__init__(f"tool check ({tool}): {check.reason}; --no-tool-check starts anyway")


class PreCheckFailedError(HgError):
    """The robot or the sensor failed while the robot held still for the tool check."""


class HoldStill:
    """A commander that computes the control law's hand wrench every tick but commands the
    start pose: the admittance is off. It is finished after ``ticks`` ticks."""

    def __init__(self, law: loop.ControlLaw, ticks: int) -> None:
        self.law = law
        self.ticks = ticks
        self.wrenches: list[np.ndarray] = []
        self.gravity_in_sensor = np.array([0.0, 0.0, -1.0])
        self._q: np.ndarray | None = None

    def start(self, state: RobotState, kin: KinematicsSnapshot, sample: WrenchSample) -> None:
        self.law.start(state, kin, sample)
        self._q = (kin.q if state.q_commanded is None else state.q_commanded).copy()
        self.gravity_in_sensor = kin.R_base_sensor.T @ np.array([0.0, 0.0, -1.0])

    def step(
        self, state: RobotState, kin: KinematicsSnapshot, sample: WrenchSample
    ) -> loop.Command:
        assert self._q is not None, "start() first"
        result = self.law.step(state, kin, sample).result
        if result is not None:
            self.wrenches.append(result.hand_in_sensor.as_array())
        return loop.Command(self._q, result)

    @property
    def finished(self) -> str | None:
        return "tool check done" if len(self.wrenches) >= self.ticks else None


def pre_check(
    robot: RobotDriver,
    source: WrenchSource,
    kinematics: Kinematics,
    make_law: Callable[[], loop.ControlLaw],
    guide: GuideConfig,
    watchdog: loop.Watchdog,
    joints: Callable[[RobotState], np.ndarray] | None = None,
    calibrate: str = "hg calibrate",
) -> RestCheck:
    """Hold the start pose for :data:`PRE_CHECK_S` through the loop and check the compensated
    wrench at rest (:func:`hgcli.core.toolcheck.check_at_rest`; ``calibrate`` is the command
    its advice names).

    Raises:
        PreCheckFailedError: the loop failed while holding (the robot holds).
    """
    ticks = max(2, round(PRE_CHECK_S * guide.rate_hz))
    holder = HoldStill(make_law(), ticks)
    outcome = loop.run(robot, source, kinematics, holder, (), watchdog=watchdog, joints=joints)
    if outcome.interrupted:
        raise KeyboardInterrupt(outcome.reason)
    if not outcome.ok or len(holder.wrenches) < 2:
        raise PreCheckFailedError(f"while holding for the tool check: {outcome.reason}")
    return check_at_rest(
        np.asarray(holder.wrenches),
        guide.translation.threshold,
        guide.rotation.threshold,
        gravity_dir=holder.gravity_in_sensor,
        calibrate=calibrate,
    )


class UnattendedSink:
    """A sink that watches every tick for motion no hand causes (:class:`UnattendedMotion`);
    :attr:`reason` names it once tripped, and the run's ``should_stop`` stops on it.

    The hand force it judges is compensated from the source's sample as read (eq. (1)), not
    the control law's when the law low-passes it (``wrench_cutoff_hz``): a 2 Hz filter leaves
    a hand's 8-12 Hz tremor as small as the sensor noise. A law that does not filter computes
    that same compensation, and its result is taken as it is."""

    def __init__(self, guide: GuideConfig, tool: ToolConfig | None = None) -> None:
        wd = guide.watchdog
        window = max(2, round(wd.unattended_window_s * guide.rate_hz))
        self.enabled = wd.unattended_min_std > 0.0
        filtered = guide.wrench_cutoff_hz > 0.0
        self.tool = tool.parameters() if tool is not None and filtered else None
        self.monitor = UnattendedMotion(
            1e-3 * wd.max_unattended_mm, window, wd.unattended_min_std,
            rest_force=guide.translation.threshold,
        )

    @property
    def reason(self) -> str | None:
        return self.monitor.reason

    def write(self, tick: loop.Tick) -> None:
        if self.enabled and tick.result is not None:
            force = (tick.result.hand_in_sensor.force if self.tool is None else
                     hand_wrench_in_sensor(tick.sample.wrench, tick.kin.R_base_sensor,
                                           self.tool).force)
            self.monitor.update(force, tick.kin.p_base_tcp)

    def close(self) -> None:
        pass


def tool_record(tool: ToolConfig, path: str | None) -> dict[str, Any]:
    """Which tool file a run compensated, and when it was calibrated (summary, recording)."""
    cal = tool.calibration or {}
    return {
        "name": tool.name,
        "file": path,
        "mass_kg": tool.mass,
        "calibration_date": cal.get("date"),
        "bias_date": cal.get("bias_date"),
    }


__all__ = [
    "PRE_CHECK_S",
    "HoldStill",
    "PreCheckFailedError",
    "ToolMismatchError",
    "UnattendedSink",
    "pre_check",
    "tool_record",
]
