"""The control loop: the one place where a driver, a wrench source, the control law and the
sinks (recording, viewer) meet."""

from __future__ import annotations

import contextlib
import gc
import logging
import time
from collections.abc import Callable, Iterator, Sequence
from dataclasses import dataclass, field
from typing import NamedTuple, Protocol

import numpy as np

from hgcli.core import controller
from hgcli.core.snapshot import KinematicsSnapshot
from hgcli.errors import DriverError, HgError, SessionEndedError, WrenchSourceError
from hgcli.kinematics import Kinematics
from hgcli.plugin_api import RobotDriver, RobotState, WrenchSample, WrenchSource

log = logging.getLogger(__name__)


class Tick(NamedTuple):
    """Everything one control tick saw and did; sinks receive it."""

    number: int  # ticks since the run started, from 0
    state: RobotState
    kin: KinematicsSnapshot
    sample: WrenchSample
    result: controller.StepResult
    compute_s: float  # wall time from reading the robot to sending the command [s]
    period_s: float  # wall time since the previous tick started [s]


@dataclass(frozen=True)
class Watchdog:
    """Conditions that make the robot hold and the run stop (see GuideConfig.watchdog)."""

    stale_wrench_s: float = 0.02
    stale_state_ticks: int = 5
    max_hand_force: float = 150.0
    max_hand_torque: float = 20.0

    def check(
        self,
        state: RobotState,
        sample: WrenchSample,
        result: controller.StepResult,
        frozen_ticks: int,
    ) -> str | None:
        if state.time - sample.time > self.stale_wrench_s:
            return (
                f"wrench source: newest sample is {1e3 * (state.time - sample.time):.1f} ms "
                f"old (limit {1e3 * self.stale_wrench_s:.1f} ms)"
            )
        if frozen_ticks >= self.stale_state_ticks:
            return f"robot: state time has not advanced for {frozen_ticks} ticks"
        f = float(np.linalg.norm(result.hand_in_sensor.force))
        if f > self.max_hand_force:
            return f"collision: hand force {f:.1f} N above {self.max_hand_force:g} N"
        t = float(np.linalg.norm(result.hand_in_sensor.torque))
        if t > self.max_hand_torque:
            return f"collision: hand torque {t:.1f} N·m above {self.max_hand_torque:g} N·m"
        return None


class Sink(Protocol):
    def write(self, tick: Tick) -> None: ...

    def close(self) -> None: ...


@dataclass
class RunOutcome:
    """How a run ended."""

    reason: str
    ok: bool
    ticks: int
    first: Tick | None = None
    last: Tick | None = None
    events: list[tuple[float, str]] = field(default_factory=list)



@contextlib.contextmanager
def _frozen_heap() -> Iterator[None]:
    """Collect once and freeze everything alive, for the duration of the run (see run())."""
    gc.collect()
    gc.freeze()
    try:
        yield
    finally:
        gc.unfreeze()


@_frozen_heap()
def run(
    robot: RobotDriver,
    source: WrenchSource,
    kinematics: Kinematics,
    params: controller.ControlParams,
    sinks: Sequence[Sink] = (),
    should_stop: Callable[[RobotState], str | None] = lambda state: None,
    feedback: str = "measured",
    watchdog: Watchdog | None = None,
) -> RunOutcome:
    """Run hand-guiding until ``should_stop`` names a reason, a plugin fails, or Ctrl-C.

    The robot and the source must be open. On any failure the robot is told to hold the last
    command it was sent, and the reason is returned (not raised): the recording is kept.

    Python's cyclic garbage collector stops the interpreter at moments of its own choosing; a
    full collection walks every object of the process (MuJoCo, Pinocchio, pydantic models: tens
    of milliseconds). Everything alive before the first tick is collected once and frozen out
    of the collector's reach, so the collections during the run only walk what the run made.
    (Switching the collector off is not an option: a tick leaves about 1 kB of cyclic garbage,
    measured.)
    """
    source.bind(robot)
    state = robot.read()
    kin = kinematics.compute(state.q)
    try:
        first_sample = source.read(state, kin)
    except WrenchSourceError as err:
        return RunOutcome(reason=f"wrench source: {err}", ok=False, ticks=0)
    cstate = controller.initial_state(kin, state.q_commanded, params, first_sample.wrench)
    last_command = (kin.q if state.q_commanded is None else state.q_commanded).copy()
    outcome = RunOutcome(reason="", ok=True, ticks=0)
    previous_start = time.perf_counter()
    index = 0
    frozen = 0
    previous_time = state.time
    watchdog = watchdog or Watchdog()
    try:
        while True:
            if index > 0:
                state = robot.read()
                frozen = frozen + 1 if state.time <= previous_time else 0
                previous_time = state.time
            start = time.perf_counter()
            if index > 0:
                kin = kinematics.compute(state.q)
            reason = should_stop(state)
            if reason:
                outcome.reason = reason
                break
            try:
                sample = source.read(state, kin)
            except WrenchSourceError as err:
                robot.hold(last_command)
                outcome.reason, outcome.ok = f"wrench source: {err}", False
                break
            kin_cmd = kinematics.compute(cstate.q_cmd)
            kin_fb = kin_cmd if feedback == "commanded" else None
            result = controller.step(cstate, sample.wrench, kin, params, kin_fb, kin_cmd)
            if not np.all(np.isfinite(result.q_command)):
                robot.hold(last_command)
                outcome.reason, outcome.ok = "control law produced a non-finite command", False
                break
            alarm = watchdog.check(state, sample, result, frozen)
            if alarm:
                robot.hold(last_command)
                outcome.reason, outcome.ok = alarm, False
                break
            robot.command(result.q_command)
            last_command = result.q_command
            cstate = result.state
            done = time.perf_counter()
            tick = Tick(index, state, kin, sample, result, done - start, start - previous_start)
            previous_start = start
            for sink in sinks:
                sink.write(tick)
            for ev in state.events:
                outcome.events.append((state.time, ev))
            if outcome.first is None:
                outcome.first = tick
            outcome.last = tick
            index += 1
    except SessionEndedError as err:
        outcome.reason, outcome.ok = f"robot: {err}", True
    except DriverError as err:
        outcome.reason, outcome.ok = f"robot: {err}", False
    except KeyboardInterrupt as err:
        try:
            robot.hold(last_command)
        except HgError:
            pass
        outcome.reason, outcome.ok = str(err) or "interrupted (Ctrl-C)", True
    outcome.ticks = index
    return outcome

