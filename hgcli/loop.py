"""The control loop: the one place where a driver, a wrench source, the control law and the
sinks (recording, viewer) meet."""

from __future__ import annotations

import contextlib
import gc
import logging
import math
import signal
import threading
import time
from collections.abc import Callable, Iterator, Sequence
from dataclasses import dataclass, field
from typing import NamedTuple, Protocol

import numpy as np
from numpy.typing import NDArray

from hgcli import interrupts
from hgcli.core import controller
from hgcli.core.snapshot import KinematicsSnapshot
from hgcli.core.spatial import Wrench
from hgcli.errors import (
    DriverError,
    HgError,
    RecordingError,
    SessionEndedError,
    WrenchSourceError,
)
from hgcli.kinematics import Kinematics
from hgcli.plugin_api import RobotDriver, RobotState, WrenchSample, WrenchSource

Array = NDArray[np.float64]

log = logging.getLogger(__name__)


class Command(NamedTuple):
    """What a commander decided for one tick.

    Attributes:
        q: the joint position command [rad].
        result: the control law's record of the tick (hand wrench, twist, groups, ...), or
            None for a commander that plays a trajectory.
    """

    q: Array
    result: controller.StepResult | None = None


class Commander(Protocol):
    """What drives the robot, tick by tick: the control law, or a trajectory player.

    The loop calls :meth:`start` once with the first reading, then :meth:`step` every tick;
    it stops when :attr:`finished` names a reason. A commander may also have a method
    ``after_command()`` (no arguments): the loop calls it each tick once the command is sent,
    for work the next tick needs that does not depend on the next reading (:class:`ControlLaw`:
    the kinematics at its command), so that it is off the next tick's read -> command path.
    """

    def start(self, state: RobotState, kin: KinematicsSnapshot, sample: WrenchSample) -> None:
        """The first reading: start from where the robot is, with no jump of the command."""

    def step(self, state: RobotState, kin: KinematicsSnapshot, sample: WrenchSample) -> Command:
        """This tick's command."""

    @property
    def finished(self) -> str | None:
        """Why the commander is done (e.g. every pose visited), or None."""


class ControlLaw:
    """The hand-guiding control law (``hgcli.core.controller``) as a commander.

    Args:
        kinematics: the arm's kinematics with the tool's frames (the command's Jacobian).
        params: the control parameters; ``params.engine`` chooses the numpy step or the
            compiled one (``hgcli.compiled``, loaded here if it is not yet: before the first
            tick). :attr:`engine` says which runs (numpy where the compiled one does not cover
            the parameters).
        feedback: ``measured`` (hold the measured TCP) or ``commanded`` (hold the command).
        wrench_alpha: the measured wrench is low-passed with this first-order factor before the
            law (:func:`low_pass_factor`); 1: not filtered. The ticks' ``sample`` stays the
            source's, unfiltered.
    """

    def __init__(
        self,
        kinematics: Kinematics,
        params: controller.ControlParams,
        feedback: str = "measured",
        wrench_alpha: float = 1.0,
    ) -> None:
        self.kinematics = kinematics
        self.params = params
        self.feedback = feedback
        self.wrench_alpha = wrench_alpha
        self._wrench: Array | None = None
        self.state: controller.ControlState | None = None
        self._fused = None
        #: with the compiled engine, ``Kinematics.compute``'s snapshots made faster (the same,
        #: bit for bit: ``compiled.MeasuredKinematics``); :func:`run` computes the measured
        #: kinematics with it, and the step then reads them in one array (a snapshot made
        #: otherwise, e.g. under a commander that wraps this law, is packed first). None with
        #: numpy; set to None, the compiled step takes the snapshot's arrays one by one.
        self.measured_kinematics = None
        #: (q_cmd, its flange pose and Jacobian), computed by :meth:`after_command` for the
        #: next step
        self._next_flange: tuple[Array, tuple[Array, Array]] | None = None
        if params.engine == "compiled":
            from hgcli import compiled
            from hgcli.core import fused

            self._fused = compiled.fused_step(params)
            if self._fused is not None:
                self.measured_kinematics = compiled.MeasuredKinematics(kinematics)
                self._T_flange_tcp = np.array(kinematics.T_flange_tcp, dtype=float)
                self._pack_kinematics = fused.pack_kinematics
        self.engine = "numpy" if self._fused is None else "compiled"

    def start(self, state: RobotState, kin: KinematicsSnapshot, sample: WrenchSample) -> None:
        self._wrench = None
        self._next_flange = None
        self.state = controller.initial_state(kin, state.q_commanded, self.params, sample.wrench)

    def after_command(self) -> None:
        """Once the tick's command is sent (:func:`run`): the compiled step's kinematics at the
        command it integrates from (``Kinematics.flange`` at ``state.q_cmd``), computed now
        for the next :meth:`step`, which uses them if its state is still this one (the same
        values it would compute: the flange's arrays are Pinocchio's copies; the state's
        arrays are not changed in place). Nothing with the numpy engine."""
        if self._fused is not None and self.state is not None:
            q_cmd = self.state.q_cmd
            self._next_flange = (q_cmd, self.kinematics.flange(q_cmd))

    def _filtered(self, sample: WrenchSample) -> WrenchSample:
        if self.wrench_alpha >= 1.0:
            return sample
        w = sample.wrench.as_array()
        self._wrench = w if self._wrench is None else self._wrench + self.wrench_alpha * (
            w - self._wrench)
        return sample._replace(wrench=Wrench.from_array(self._wrench))

    def step(self, state: RobotState, kin: KinematicsSnapshot, sample: WrenchSample) -> Command:
        assert self.state is not None, "start() first"
        sample = self._filtered(sample)
        if self._fused is not None:  # the command's kinematics fused into the step
            ready, self._next_flange = self._next_flange, None
            if ready is not None and ready[0] is self.state.q_cmd:
                T_flange, J_flange = ready[1]
            else:
                T_flange, J_flange = self.kinematics.flange(self.state.q_cmd)
            measured = self.measured_kinematics
            if measured is not None:  # one kernel, loaded before the run, whatever made kin
                K = measured.last_packed if kin is measured.last else self._pack_kinematics(kin)
                result = self._fused.step_measured(
                    self.state, sample.wrench, K, self.params, T_flange, J_flange,
                    self._T_flange_tcp, self.feedback == "commanded",
                )  # fmt: skip
                self.state = result.state
                return Command(result.q_command, result)
            result = self._fused.step_flange(
                self.state, sample.wrench, kin, self.params, T_flange, J_flange,
                self.kinematics.T_flange_tcp, self.feedback == "commanded",
            )  # fmt: skip
            self.state = result.state
            return Command(result.q_command, result)
        kin_cmd = self.kinematics.compute(self.state.q_cmd)
        kin_fb = kin_cmd if self.feedback == "commanded" else None
        result = controller.step(self.state, sample.wrench, kin, self.params, kin_fb, kin_cmd)
        self.state = result.state
        return Command(result.q_command, result)

    @property
    def finished(self) -> str | None:
        return None


def low_pass_factor(cutoff_hz: float, period: float) -> float:
    """The factor of a first-order low-pass y += alpha (x - y) with ``cutoff_hz`` sampled every
    ``period`` [s]: alpha = 1 - exp(-2 pi f_c T); 1 (no filter) for a cutoff of 0."""
    return 1.0 if cutoff_hz <= 0.0 else 1.0 - float(np.exp(-2.0 * np.pi * cutoff_hz * period))


class Tick(NamedTuple):
    """Everything one control tick saw and did; sinks receive it."""

    number: int  # ticks since the run started, from 0
    state: RobotState
    kin: KinematicsSnapshot
    sample: WrenchSample
    result: controller.StepResult | None  # None when a trajectory player commands
    compute_s: float  # wall time from reading the robot to sending the command [s]
    period_s: float  # wall time since the previous tick started [s]
    q_command: Array | None = None  # the joint command sent this tick [rad]


#: [m] the largest following error any watchdog accepts (``WatchdogConfig`` refuses more).
MAX_FOLLOWING_ERROR = 0.05


@dataclass(frozen=True)
class Watchdog:
    """Conditions that make the robot hold and the run stop (see GuideConfig.watchdog).

    Attributes:
        max_following_error: [m] the TCP of the command last sent (kinematics at it) and the
            measured TCP may be this far apart; beyond, the robot is not following (a servo
            too soft, a collision the wrench does not show, a wrong model). Capped at
            :data:`MAX_FOLLOWING_ERROR` whatever is asked.
    """

    stale_wrench_s: float = 0.02
    stale_state_ticks: int = 5
    max_hand_force: float = 150.0
    max_hand_torque: float = 20.0
    max_following_error: float = MAX_FOLLOWING_ERROR

    def check(
        self,
        state: RobotState,
        sample: WrenchSample,
        result: controller.StepResult | None,
        frozen_ticks: int,
        following_error: float = 0.0,
    ) -> str | None:
        """The reason to stop, or None; ``following_error`` [m] as :meth:`run` measures it."""
        limit = min(self.max_following_error, MAX_FOLLOWING_ERROR)
        if not following_error <= limit:  # also NaN
            return (
                f"following error: the TCP is {1e3 * following_error:.1f} mm from its command "
                f"(limit {1e3 * limit:g} mm)"
            )
        if state.time - sample.time > self.stale_wrench_s:
            return (
                f"wrench source: newest sample is {1e3 * (state.time - sample.time):.1f} ms "
                f"old (limit {1e3 * self.stale_wrench_s:.1f} ms)"
            )
        if frozen_ticks >= self.stale_state_ticks:
            return f"robot: state time has not advanced for {frozen_ticks} ticks"
        if result is None:  # no hand wrench: the tool is not compensated (calibration)
            return None
        hand = result.hand_in_sensor
        f = _norm(hand.force)
        if f > self.max_hand_force:
            return f"collision: hand force {f:.1f} N above {self.max_hand_force:g} N"
        t = _norm(hand.torque)
        if t > self.max_hand_torque:
            return f"collision: hand torque {t:.1f} N·m above {self.max_hand_torque:g} N·m"
        return None


def _norm(x: Array) -> float:
    """``float(np.linalg.norm(x))``, the same value: for a 1-D float64 array numpy computes
    ``sqrt(x.dot(x))``, done here without its argument handling (2 of its 2.5 us)."""
    if x.__class__ is np.ndarray and x.ndim == 1 and x.dtype.char == "d":
        return math.sqrt(x.dot(x))
    return float(np.linalg.norm(x))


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
    interrupted: bool = False  # Ctrl-C or SIGTERM ended it


@contextlib.contextmanager
def frozen_heap() -> Iterator[None]:
    """Collect once and freeze everything alive, for the duration of the block (see run()).

    Also used around a whole session (``hgcli.calibration.run``, ``hgcli.guiding``): entered
    before the robot is opened, the full collection (80-100 ms once numba, MuJoCo and
    Pinocchio are loaded: an FRI controller at 5 ms counts that as missed answers) happens
    while no peer waits, and the ones that run() makes before each loop then walk only what
    is new (microseconds). Nested blocks unfreeze only when the outermost ends."""
    global _frozen_depth
    gc.collect()
    gc.freeze()
    _frozen_depth += 1
    try:
        yield
    finally:
        _frozen_depth -= 1
        if _frozen_depth == 0:
            gc.unfreeze()


_frozen_depth = 0


@contextlib.contextmanager
def sigterm_stops() -> Iterator[None]:
    """SIGTERM ends a run as Ctrl-C does: the robot holds and the sinks are flushed (the `hg`
    command line takes SIGTERM so for its whole life: :mod:`hgcli.interrupts`)."""
    if threading.current_thread() is not threading.main_thread() or interrupts.installed():
        yield
        return

    def handler(signum: int, frame: object) -> None:
        raise KeyboardInterrupt("terminated (SIGTERM)")

    previous = signal.signal(signal.SIGTERM, handler)
    try:
        yield
    finally:
        signal.signal(signal.SIGTERM, previous)


def _kinematics_of(
    kinematics: Kinematics, commander: Commander
) -> tuple[Callable[[Array], KinematicsSnapshot], Callable[[Array], Array]]:
    """What :func:`run` computes a tick's kinematics with: the snapshot at the measured joints,
    and the TCP position of a command (the watchdog's following error). ``Kinematics.compute``,
    or, for a compiled control law on the same kinematics, its ``measured_kinematics`` (the
    same values, bit for bit, in a fraction of the time; the law's step then reads them
    without repacking)."""
    measured = getattr(commander, "measured_kinematics", None)
    if measured is None or getattr(commander, "kinematics", None) is not kinematics:
        return kinematics.compute, lambda q: kinematics.compute(q).p_base_tcp
    return measured, measured.tcp_position


@frozen_heap()
def run(
    robot: RobotDriver,
    source: WrenchSource,
    kinematics: Kinematics,
    commander: Commander,
    sinks: Sequence[Sink] = (),
    should_stop: Callable[[RobotState], str | None] = lambda state: None,
    watchdog: Watchdog | None = None,
    joints: Callable[[RobotState], Array] | None = None,
    then_hold: bool = False,
) -> RunOutcome:
    """Drive the robot with ``commander`` until it or ``should_stop`` names a reason, a plugin
    fails, a watchdog trips, or Ctrl-C.

    With ``then_hold``, Ctrl-C and SIGTERM are held from the moment the loop ends
    (:func:`hgcli.interrupts.hold`); the caller releases them once the run is wound down.

    Hand-guiding (commander :class:`ControlLaw`) and calibration (a trajectory player) run
    through this one loop, so both have the same watchdog, hold on failure, Ctrl-C and sinks.
    The robot and the source must be open. On any failure the robot is told to hold the last
    command it was sent, and the reason is returned (not raised): what the sinks got is kept.
    ``joints`` gives the joint positions the kinematics is computed at from a state (default
    the reported ones; e.g. the link side estimated from motor-side readings, eq. (E1) of
    :mod:`hgcli.core.elasticity`).

    Python's cyclic garbage collector stops the interpreter at moments of its own choosing; a
    full collection walks every object of the process (MuJoCo, Pinocchio, pydantic models: tens
    of milliseconds). Everything alive before the first tick is collected once and frozen out
    of the collector's reach, so the collections during the run only walk what the run made.
    (Switching the collector off is not an option: a tick leaves about 1 kB of cyclic garbage,
    measured.)
    """
    source.bind(robot)
    where = joints or (lambda s: s.q)
    at, tcp_at = _kinematics_of(kinematics, commander)
    state = robot.read()
    kin = at(where(state))
    try:
        first_sample = source.read(state, kin)
    except WrenchSourceError as err:
        return RunOutcome(reason=f"wrench source: {err}", ok=False, ticks=0)
    commander.start(state, kin, first_sample)
    last_command = (kin.q if state.q_commanded is None else state.q_commanded).copy()
    # the TCP position of the command last sent (the watchdog's following error): computed
    # once the command is sent, so that the next tick's read -> command path does not
    # (the same value the next tick would compute; the robot is waited for meanwhile)
    sent = tcp_at(last_command)
    isfinite = np.isfinite
    after_sending = getattr(commander, "after_command", None)
    outcome = RunOutcome(reason="", ok=True, ticks=0)
    previous_start = time.perf_counter()
    index = 0
    frozen = 0
    previous_time = state.time
    watchdog = watchdog or Watchdog()
    try:
        try:
            while True:
                interrupts.checkpoint()  # a Ctrl-C held during an import: before any command
                if index > 0:
                    state = robot.read()
                    frozen = frozen + 1 if state.time <= previous_time else 0
                    previous_time = state.time
                start = time.perf_counter()
                if index > 0:
                    kin = at(where(state))
                reason = should_stop(state) or commander.finished
                if reason:
                    outcome.reason = reason
                    break
                try:
                    sample = source.read(state, kin)
                except WrenchSourceError as err:
                    robot.hold(last_command)
                    outcome.reason, outcome.ok = f"wrench source: {err}", False
                    break
                try:
                    command = commander.step(state, kin, sample)
                except HgError as err:
                    robot.hold(last_command)
                    what = "wrench source" if isinstance(err, WrenchSourceError) else "commander"
                    outcome.reason, outcome.ok = f"{what}: {err}", False
                    break
                if not isfinite(command.q).all():
                    robot.hold(last_command)
                    outcome.reason = "the commander produced a non-finite command"
                    outcome.ok = False
                    break
                following = _norm(sent - kin.p_base_tcp)
                alarm = watchdog.check(state, sample, command.result, frozen, following)
                if alarm:
                    robot.hold(last_command)
                    outcome.reason, outcome.ok = alarm, False
                    break
                robot.command(command.q)
                last_command = command.q
                done = time.perf_counter()
                sent = tcp_at(last_command)  # the next tick's following error, off its path
                if after_sending is not None:
                    after_sending()
                tick = Tick(
                    index,
                    state,
                    kin,
                    sample,
                    command.result,
                    done - start,
                    start - previous_start,
                    command.q,
                )
                previous_start = start
                try:
                    for sink in sinks:
                        sink.write(tick)
                except RecordingError as err:  # a full disk: hold, keep what was written, stop
                    robot.hold(last_command)
                    outcome.reason, outcome.ok = f"recording: {err}", False
                    break
                for ev in state.events:
                    outcome.events.append((state.time, ev))
                if outcome.first is None:
                    outcome.first = tick
                outcome.last = tick
                index += 1
        finally:
            if then_hold:  # the hold, the end of the sessions and the summary run uncut
                interrupts.hold()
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
        outcome.interrupted = True
    outcome.ticks = index
    return outcome
