"""The `iiwa` robot: a KUKA LBR iiwa through FRI, as the client of a Sunrise joint overlay.

The Sunrise application on the robot opens an FRI session towards this computer and starts a
joint-position overlay on a position hold (docs/fri.md). The driver is the FRI client:

- :meth:`IiwaDriver.read` answers the controller's monitoring messages until the next one that
  wants a joint command in COMMANDING_ACTIVE, and returns it as a :class:`RobotState`:
  measured joint positions, measured and external joint torques (times ``torque_sign``, so that
  ``tau_external = J^T w_ext``), and the interpolator (ipo) position as ``q_commanded``.
- :meth:`IiwaDriver.command` checks the target against the joint ranges and speeds of the
  robot model (:mod:`hg_iiwa.guard`) and sends it as that message's answer.
- Whenever the caller is not driving (after :meth:`IiwaDriver.open`, after :meth:`hold`, after
  the run stopped, between two overlays) a keep-alive thread (:mod:`hg_iiwa.keepalive`)
  answers every message: monitoring ones with the header, commanding ones with a stop of the
  commanded motion at a bounded deceleration (:mod:`hg_iiwa.brake`) and then the position it
  came to rest at. The controller never sees the client fall silent while it commands.
- The run stops with a :class:`DriverError` naming the reason when the connection quality
  drops below GOOD, a safety stop is reported, nothing arrives for ``receive_timeout_s``, a
  target is refused (it is not sent: the motion is brought to rest from the last target sent),
  or the overlay is not one it may command (client command mode other than POSITION, control
  mode other than position control, a command period other than the control period). A
  normal end of the overlay by the controller (good quality) is a :class:`SessionEndedError`,
  raised once: the driver goes on answering, and a later :meth:`read` waits for the next
  overlay of the same session.
- :meth:`close` ends the session the way the controller expects: if an overlay is still being
  commanded, the motion is brought to rest, then every answer sets the boolean output
  ``stop_output``, which the Sunrise application watches and answers by ending the overlay
  (docs/fri.md, "Ending a session"); the driver answers until the controller has left
  COMMANDING_ACTIVE or ``end_timeout_s`` has passed. :attr:`ended_cleanly` says which.

The parts: codec (:mod:`hg_iiwa.codec`), client session (:mod:`hg_iiwa.session`), socket
(:mod:`hg_iiwa.transport`), receiving (:mod:`hg_iiwa.receiver`), the state a message reports
(:mod:`hg_iiwa.state`), the target guard, the stop ramp, the keep-alive and the real-time
priority (:mod:`hg_iiwa.realtime`); this module wires them to the driver interface. It never
imports MuJoCo.
"""

from __future__ import annotations

import logging
import time
import weakref
from contextlib import ExitStack
from typing import Any

import numpy as np

from hgcli.api import (
    DriverError,
    PluginContext,
    RobotDriver,
    RobotState,
    SessionEndedError,
    read_robot_model,
)

from .brake import StopRamp
from .codec import Framing, encode_command, framing_for
from .guard import TargetGuard
from .keepalive import KeepAlive
from .latency import LatencyHistogram
from .messages import N_JOINTS, Array, Command, Quality, SafetyState, SessionState
from .options import IiwaConfig
from .realtime import realtime_priority
from .receiver import Received, Receiver
from .session import ClientSession, Reaction
from .state import StateReader
from .transport import UdpTransport

log = logging.getLogger(__name__)

__all__ = ["IiwaConfig", "IiwaDriver"]

#: Answers counted before the late fraction is judged against ``late_warning``.
_LATE_MIN_ANSWERS = 200
#: After the controller ended the overlay a close asked for, how long the client goes on
#: answering the monitoring messages while the application closes the session [s].
_LINGER_S = 0.5


class IiwaDriver(RobotDriver):
    """The FRI client for a KUKA LBR iiwa in a joint-position overlay.

    Closing reports (:attr:`ended_cleanly`) False when the controller had to end the overlay
    itself for a connection problem (answers too late or missing, silence), or when an
    overlay the driver commanded was still running after ``end_timeout_s``.
    """

    Config = IiwaConfig
    #: FRI's measured joint positions are the motors' (behind the elastic transmission).
    joint_sensing = "motor"

    def __init__(self, config: IiwaConfig, context: PluginContext) -> None:  # type: ignore[override]
        super().__init__(config, context)
        self.cfg = config
        model = read_robot_model(self.model_path)
        if model.n_joints != N_JOINTS:
            raise DriverError(f"iiwa: FRI commands {N_JOINTS} joints; the robot model "
                              f"{model.path} has {model.n_joints}")
        self._guard = TargetGuard.from_model(model, config.joint_limit_margin_deg,
                                             config.joint_speed_fraction)
        self._fixed_framing = (None if config.fri_version == "auto"
                               else framing_for(config.fri_version))
        self._transport = UdpTransport(config.client_host, config.client_port,
                                       config.controller_host, config.controller_port)
        self._transport.busy_poll_s = config.busy_poll_us * 1e-6
        self._unbind: weakref.finalize | None = None
        if context.scenario is not None:
            log.warning("the iiwa driver ignores the operator scenario %s: a simulated operator "
                        "pushes in `hg fri-sim --operator`", context.scenario)
        self._reset()

    def _reset(self) -> None:
        self._session = ClientSession(command_period_s=self.context.period)
        self._rx = Receiver(self._transport, self._session, self._fixed_framing, self._observe)
        self._states = StateReader(self._guard.n_joints, self.cfg.torque_sign,
                                   self.cfg.record_input)
        self._keeper = KeepAlive(self._answer_next, self._on_silence, self._on_keep_error,
                                 self._silence_limit_s, name="iiwa-keep-alive")
        self._resources = ExitStack()  # what _open acquired, released by _close
        self._pending: Received | None = None  # the message the next command() answers
        self._older: list[Received] = []  # messages queued before it, answered with it
        self._last_command: Array | None = None  # the last target sent [rad]
        self._prev_command: Array | None = None  # the target sent before it [rad]
        self._ramp: StopRamp | None = None  # what the keep-alive answers commanding messages with
        self._state: RobotState | None = None
        self._active = False  # commanding an overlay that is in COMMANDING_ACTIVE
        self._ended: str | None = None  # why the run stopped (the first failure, else the last end)
        self._ended_normally = False
        self._stopped = False  # a stop to raise to the caller (a normal end: raised once)
        self._clean = True  # no connection problem made the controller end an overlay
        self._ending = False  # close() is winding the session down
        self._silent = False  # the keep-alive cannot run: nothing arrives or the socket failed
        self._overlays = 0
        self._commands = 0  # the caller's targets sent (one per commanded tick)
        self._answers = 0  # every answer with a joint target, the keep-alive's included
        self._late_warned = False
        self._end: dict[str, Any] | None = None  # how close() left the session
        self._latency = LatencyHistogram()
        self._processing = LatencyHistogram()
        self._start_deadline = float("inf")

    # -- life cycle -------------------------------------------------------------------------
    @classmethod
    def probe_period(cls, config: IiwaConfig) -> float | None:  # type: ignore[override]
        """The controller's command period [s]: send period x receive multiplier of its first
        message (None if it does not send its send period).

        Binds the client port, waits up to ``connect_timeout_s`` for one valid monitoring
        message, and closes the port again (the controller keeps sending: the driver's own
        ``open`` finds the session where it is).

        Raises:
            DriverError: the port cannot be bound, or nothing valid arrived (the message
                names what was ignored, as ``open`` does).
        """
        transport = UdpTransport(config.client_host, config.client_port,
                                 config.controller_host, config.controller_port)
        framing = None if config.fri_version == "auto" else framing_for(config.fri_version)
        transport.open()
        try:
            rx = Receiver(transport, ClientSession(), framing, lambda reaction: None)
            got = rx.poll(config.connect_timeout_s)
            if got is None:
                raise DriverError(rx.silence(config.connect_timeout_s))
        finally:
            transport.close()
        msg = got.reaction.message
        if not msg.send_period_ms:
            return None
        period_s = msg.send_period_ms * max(1, msg.receive_multiplier or 1) * 1e-3
        log.info("FRI controller %s:%d commands every %g ms", *transport.peer, period_s * 1e3)
        return period_s

    def bind(self) -> tuple[str, int]:
        """Bind the FRI socket now (``open`` does it otherwise); returns the local address.

        Follow it with ``open()``; a driver bound but never opened closes its socket when it
        is garbage-collected.
        """
        address = self._transport.open()
        if self._unbind is None:
            self._unbind = weakref.finalize(self, self._transport.close)
        return address

    def _open(self) -> None:
        self._reset()
        with ExitStack() as stack:
            stack.callback(self._transport.close)
            self.bind()
            stack.enter_context(realtime_priority(self.cfg.realtime_priority))
            self._start_deadline = time.perf_counter() + self.cfg.start_timeout_s
            first = self._receive(self.cfg.connect_timeout_s)
            self._resources = stack.pop_all()
        self._answer_held(first)
        framing = self._rx.framing
        log.info("FRI session with %s:%d: %s, framing %s", *self._transport.peer,
                 first.reaction.state.name, framing.value if framing else "?")
        self._keep()

    def _close(self) -> bool:
        self._keeper.stop()
        try:
            if self._active and not self._silent:
                self._wind_down()
        finally:
            self._resources.close()  # the scheduling policy, the socket
        self._report_late(final=True)
        log.info("FRI client closed: %s", self.status())
        return self._clean and not self._active

    def _wind_down(self) -> None:
        """Bring the commanded motion to rest, ask the application to end the overlay
        (``stop_output``) and answer until the controller has left COMMANDING_ACTIVE."""
        self._ending = True
        ramp = self._ramp or self._stop_ramp()
        self._ramp = ramp
        t0 = time.perf_counter()
        answered = 0
        if self._pending is not None:
            self._answer_pending(ramp.next(), self._stop_request(ramp))
            answered += 1
        self._answer_owed()
        period = self._command_period_s()
        deadline = t0 + ramp.steps * period + self.cfg.end_timeout_s
        requested_at: float | None = None
        silent_since = time.perf_counter()
        while self._active:
            now = time.perf_counter()
            if now >= deadline:
                break
            try:
                got = self._rx.poll(min(deadline - now, self.cfg.receive_timeout_s))
            except DriverError as err:
                log.warning("iiwa: ending the session: %s", err)
                self._clean = False
                break
            if got is None:
                if time.perf_counter() - silent_since >= self.cfg.receive_timeout_s:
                    self._clean = False
                    break
                continue
            silent_since = time.perf_counter()
            if got.reaction.wants_command:
                io = self._stop_request(ramp)
                if io and requested_at is None:
                    requested_at = time.perf_counter()
                self._pending = got
                self._answer_pending(ramp.next(), io)
                answered += 1
            elif got.reaction.due:
                self._answer_header(got)
        left = not self._active
        linger_until = min(deadline, time.perf_counter() + _LINGER_S)
        while left and self._session.state is not SessionState.IDLE:
            # the application closes the session next: answer the monitoring messages until
            # it has, so that the controller never rates the client down meanwhile
            now = time.perf_counter()
            if now >= linger_until:
                break
            try:
                got = self._rx.poll(linger_until - now)
            except DriverError:
                break
            if got is not None and got.reaction.due:
                self._answer_header(got)
        self._end = {
            "braking_periods": ramp.steps,
            "stop_requested_after_s": None if requested_at is None else requested_at - t0,
            "answers": answered,
            "seconds": time.perf_counter() - t0,
            "overlay_ended": left,
            "controller_state": self._session.state.name,
        }
        if not left:
            self._clean = False
            what = (f"after setting {self.cfg.stop_output}" if self.cfg.stop_output
                    else "(stop_output is off: the client cannot ask)")
            log.warning("iiwa: the controller did not end the overlay within %g s %s (%d "
                        "answers in %.2f s, controller in %s); the client stops answering at "
                        "rest and the controller will abort the overlay for the missing "
                        "answers", self.cfg.end_timeout_s, what, answered,
                        self._end["seconds"], self._session.state.name)

    def _stop_request(self, ramp: StopRamp) -> tuple[tuple[str, float], ...]:
        """The output that asks the application to end the overlay, once at rest."""
        if self.cfg.stop_output and self._ending and ramp.at_rest:
            return ((self.cfg.stop_output, 1.0),)
        return ()

    # -- driver interface -------------------------------------------------------------------
    def read(self) -> RobotState:
        if not self.is_open:
            raise DriverError("iiwa: read() before open()")
        self._take_over()
        if self._pending is not None:  # the loop did not command the last tick: hold
            self._answer_pending(self._last_command)
        self._answer_owed()
        self._ramp = None
        while True:
            got = self._receive(self.cfg.receive_timeout_s)
            batch = [got]
            if got.reaction.wants_command and not self._stopped:
                got, older = self._rx.drain(got)
                batch = [*older, got]
            if self._stopped:  # a message of this batch stopped the run
                if self._active and self._ramp is None:
                    self._ramp = self._stop_ramp()
                for r in batch:
                    self._answer_held(r)
                self._keep()
                self._raise_if_ended()
            if got.reaction.wants_command:
                self._older = batch[:-1]
                break
            if got.reaction.due:
                self._answer_header(got)
            if not self._active and time.perf_counter() > self._start_deadline:
                self._keep()
                raise self._fail(f"no FRI overlay started within {self.cfg.start_timeout_s:g} s "
                                 f"(controller in {got.reaction.state.name}): start the Sunrise "
                                 "application's joint overlay")
        msg = got.reaction.message
        if not self._active:  # the first commanding tick of an overlay: start at the hold
            assert msg.ipo is not None and msg.ipo.q_ipo is not None  # receiver.missing_field
            self._last_command = msg.ipo.q_ipo.copy()
            self._prev_command = self._last_command
            self._active = True
            self._overlays += 1
        self._pending = got
        period = self._send_period_s()
        self._transport.period_s = period  # when the next datagram is due (busy_poll_us)
        self._state = self._states.state(msg, period)
        return self._state

    def command(self, q: Array) -> None:
        self._take_over()
        if self._pending is None:
            raise DriverError("iiwa: command() without a tick to answer (call read() first)")
        target = np.asarray(q, dtype=float)
        problem = self._check(target)
        if problem is not None:  # not sent: the motion comes to rest from the last target
            self._ramp = self._stop_ramp()
            self._answer_pending(self._ramp.next())
            error = self._fail(problem)
            self._keep()
            raise error
        self._answer_pending(target)
        self._commands += 1

    def hold(self, q: Array) -> None:
        """Hold still at ``q`` until the next :meth:`read`, :meth:`command` or :meth:`close`:
        the keep-alive thread answers every message in the caller's place, so that the caller
        may pause (plan, save) without the controller ending the overlay.

        ``q`` equal to the last target sent (what the control loop passes when it stops) brings
        the commanded motion to rest at ``stop_deceleration_deg_s2`` first, from the speed of
        the last two targets; any other valid target is held as it is (an invalid one: the last
        target). It stops like :meth:`read` would, for the same reasons.

        The thread answers only when the interpreter lets it run (see :mod:`hg_iiwa.keepalive`
        on the switch interval)."""
        if not self.is_open or self._stopped:
            return  # the keep-alive already answers, if anything still arrives
        self._keeper.stop()
        if self._active:
            target = np.asarray(q, dtype=float)
            last = self._last_command
            if last is not None and target.shape == last.shape and np.allclose(
                    target, last, rtol=0.0, atol=1e-12):
                self._ramp = self._stop_ramp()
            else:
                held = target if self._check(target) is None else last
                assert held is not None
                self._ramp = StopRamp(held, held, self._command_period_s(), 1.0)
            if self._pending is not None:
                self._answer_pending(self._ramp.next())
        self._answer_owed()
        self._keep()

    def last_state(self) -> RobotState:
        if self._state is not None:
            return self._state
        msg = self._rx.last_message
        if msg is None or msg.q_measured is None:
            raise DriverError("iiwa: no robot state received yet")
        return self._states.state(msg, self._send_period_s(), anchor=False)

    def status(self) -> dict[str, Any]:
        host, port = self._transport.peer
        framing = self._rx.framing
        period = self._command_period_s()
        late = self._latency.count_above(period)
        answers = self._latency.count
        return {
            "controller": f"{host}:{port}",
            "fri_version": self.cfg.fri_version,
            "framing": framing.value if framing else None,
            "send_period_ms": self._send_period_s() * 1e3,
            "receive_multiplier": self._session.receive_multiplier,
            "received": self._session.received,
            "answered": self._session.answered,
            "commands": self._commands,
            "target_answers": self._answers,
            "overlays": self._overlays,
            "dropped": {"foreign": self._transport.foreign, "stale": self._session.stale,
                        "replayed": self._session.replayed,
                        "out_of_window": self._session.out_of_window,
                        **dict.copy(self._rx.dropped)},  # atomic copy: the keep-alive counts
            "resynchronised": self._session.resynchronised,
            "superseded": self._rx.superseded,
            "transitions": list(self._rx.transitions),
            "answer_latency_us": self._latency.summary_us(),
            "processing_latency_us": self._processing.summary_us(),
            "late_answers": late,
            "late_fraction": late / answers if answers else None,
            "ended": self._ended,
            "end": None if self._end is None else dict(self._end),
            "ended_cleanly": self.ended_cleanly,
        }

    @property
    def latency(self) -> LatencyHistogram:
        """Datagram in -> command out [s] of every COMMANDING_ACTIVE answer: from the
        datagram's arrival in the kernel to the hand-over of the answer to ``sendto``."""
        return self._latency

    @property
    def processing(self) -> LatencyHistogram:
        """As :attr:`latency`, but from the return of the receive call [s]."""
        return self._processing

    # -- receiving ----------------------------------------------------------------------------
    def _receive(self, timeout_s: float) -> Received:
        got = self._rx.poll(timeout_s)
        if got is None:
            self._silent = True
            raise self._fail(self._rx.silence(timeout_s))
        return got

    def _observe(self, reaction: Reaction) -> None:
        """Record what each message means for the run (state, quality, safety, mode); the
        caller of the poll acts on :attr:`_ended`."""
        msg = reaction.message
        state = reaction.state
        if self._active and state is not SessionState.COMMANDING_ACTIVE:
            # With a good connection this is the application ending the overlay: a normal
            # end. With a bad one, the controller aborted it for the missing answers.
            self._active = False
            self._ramp = None
            self._start_deadline = time.perf_counter() + self.cfg.start_timeout_s
            good = msg.quality >= Quality.GOOD
            self._clean = self._clean and good
            self._record(f"controller left COMMANDING_ACTIVE for {state.name} (quality "
                         f"{msg.quality.name}): the overlay has ended", normal=good)
            return
        if reaction.previous.commanding and not state.commanding:
            self._record(f"controller ended the overlay before commanding began (now "
                         f"{state.name}, quality {msg.quality.name})")
            return
        if not state.commanding:
            return
        if state is SessionState.COMMANDING_WAIT and reaction.changed:
            self._ramp = None  # a new overlay: nothing of the previous one carries over
        if reaction.refusal is not None:
            self._record(reaction.refusal)
        elif msg.quality < Quality.GOOD:
            self._record(f"FRI connection quality {msg.quality.name} is below GOOD in "
                         f"{state.name}")
        elif msg.safety_state not in (None, SafetyState.NORMAL_OPERATION):
            self._record(f"controller reports {msg.safety_state.name} in {state.name}")
        if state is SessionState.COMMANDING_WAIT and msg.ipo is not None:
            self._last_command = msg.ipo.q_ipo
            self._prev_command = msg.ipo.q_ipo

    def _record(self, reason: str, normal: bool = False) -> None:
        """Note why the run stops, unless :meth:`close` is ending the session. The first
        failure is kept: what follows it (the controller ending the overlay, silence) is its
        consequence; a normal end not yet raised gives way to a failure."""
        if self._ending or (self._stopped and not self._ended_normally):
            return
        if self._ended != reason:
            log.info("iiwa: stopped: %s", reason)  # the caller shows the reason
        self._ended = reason
        self._ended_normally = normal
        self._stopped = True

    # -- the keep-alive (its thread) ----------------------------------------------------------
    def _keep(self) -> None:
        """Let the keep-alive answer until the caller drives again (if anything arrives)."""
        if not self._silent:
            self._keeper.start()

    def _answer_next(self, timeout_s: float) -> bool:
        """Answer the next message within ``timeout_s`` [s]; False if none came."""
        got = self._rx.poll(timeout_s)
        if got is None:
            return False
        self._answer_held(got)
        return True

    def _answer_held(self, got: Received) -> None:
        """Answer ``got`` in the caller's place: a commanding message with the stop ramp's
        next target (the last target when none runs), any other due one with the header."""
        reaction = got.reaction
        if reaction.wants_command:
            if self._last_command is None:  # an overlay that ran before this client: its hold
                ipo = reaction.message.ipo
                assert ipo is not None and ipo.q_ipo is not None  # receiver.missing_field
                self._last_command = self._prev_command = ipo.q_ipo
            self._pending = got
            self._answer_pending(self._ramp.next() if self._ramp else self._last_command)
        elif reaction.due:
            self._answer_header(got)

    def _silence_limit_s(self) -> float:
        """The longest silence the keep-alive accepts [s]: ``receive_timeout_s`` while an
        overlay is commanded, ``connect_timeout_s`` outside one (nothing moves then)."""
        return self.cfg.receive_timeout_s if self._active else self.cfg.connect_timeout_s

    def _on_silence(self) -> None:
        self._silent = True
        self._clean = self._clean and not self._active
        self._record(self._rx.silence(self._silence_limit_s()))

    def _on_keep_error(self, err: Exception) -> None:
        self._silent = True
        self._clean = self._clean and not self._active
        self._record(f"FRI keep-alive failed: {err}")

    # -- answering ----------------------------------------------------------------------------
    def _send(self, cmd: Command) -> int:
        return self._transport.send(encode_command(cmd, self._rx.framing or Framing.RAW))

    def _answer_pending(self, q: Array | None, io: tuple[tuple[str, float], ...] = ()) -> None:
        """Answer the pending message with ``q`` [rad] (None: the last target), and before it
        every message that was queued with it (the superseded ones get the same target)."""
        assert self._pending is not None
        target = q if q is not None else self._last_command
        for older in self._older:
            if older.reaction.wants_command:
                self._answer_one(older, target, io)
            elif older.reaction.due:
                self._answer_header(older)
        self._older = []
        self._answer_one(self._pending, target, io)
        self._pending = None
        self._prev_command = self._last_command
        self._last_command = target
        self._report_late()

    def _answer_header(self, got: Received) -> None:
        """Answer a due message that wants no joint target (monitoring states, a refusal)."""
        self._send(self._session.answer(got.reaction))
        self._rx.settle(got)

    def _answer_owed(self) -> None:
        """Answer what was taken from the socket but not answered, in the caller's place
        (an interruption between receiving and answering leaves such messages)."""
        for got in list(self._rx.owed):
            if got is not self._pending and got not in self._older:
                self._answer_held(got)

    def _answer_one(self, got: Received, target: Array | None,
                    io: tuple[tuple[str, float], ...]) -> None:
        reaction, datagram = got
        sent = self._send(self._session.answer(reaction, target, io))
        self._rx.settle(got)
        self._latency.add((sent - datagram.arrived_ns) * 1e-9)
        self._processing.add((sent - datagram.returned_ns) * 1e-9)
        self._answers += 1

    def _stop_ramp(self) -> StopRamp:
        """A stop from the speed of the last two targets sent (at rest: the last target)."""
        last = self._last_command
        assert last is not None
        prev = self._prev_command if self._prev_command is not None else last
        return StopRamp(last, prev, self._command_period_s(),
                        np.deg2rad(self.cfg.stop_deceleration_deg_s2),
                        (self._guard.q_min, self._guard.q_max))

    def _check(self, q: Array) -> str | None:
        """Why ``q`` [rad] must not be sent, or None (:class:`~hg_iiwa.guard.TargetGuard`)."""
        return self._guard.check(q, self._last_command, self._command_period_s())

    def _fail(self, reason: str, normal: bool = False) -> DriverError:
        """Stop the run; the error to raise (``normal``: the overlay's end)."""
        self._record(reason, normal)
        self._pending = None
        return SessionEndedError(reason) if normal else DriverError(reason)

    def _raise_if_ended(self) -> None:
        """Raise the reason the run stopped; a normal end of an overlay is raised once (a later
        :meth:`read` waits for the next overlay), a failure every time."""
        if not self._stopped:
            return
        assert self._ended is not None
        if self._ended_normally:
            self._stopped = False
            raise SessionEndedError(self._ended)
        raise DriverError(self._ended)

    def _take_over(self) -> None:
        """Stop the keep-alive so that the caller drives; if the run has stopped, raise the
        reason instead and leave the keep-alive answering."""
        self._raise_if_ended()
        self._keeper.stop()
        if self._stopped:  # recorded while the keep-alive stopped
            self._keep()
            self._raise_if_ended()

    def _report_late(self, final: bool = False) -> None:
        """Warn once when more than ``late_warning`` of the answers were late."""
        n = self._latency.count
        if self._late_warned or n < _LATE_MIN_ANSWERS or (n % 100 and not final):
            return
        period = self._command_period_s()
        late = self._latency.count_above(period)
        if late > self.cfg.late_warning * n:
            self._late_warned = True
            log.warning("iiwa: %d of %d answers (%.1f %%) were later than the command period "
                        "of %g ms: the controller rates the connection down and a real one "
                        "aborts the overlay below GOOD; use a longer send period in the Sunrise "
                        "application, or realtime_priority (docs/fri.md, 'Latency')", late, n,
                        100.0 * late / n, period * 1e3)

    # -- periods ------------------------------------------------------------------------------
    def _send_period_s(self) -> float:
        msg = self._rx.last_message
        if msg is not None and msg.send_period_ms:
            return msg.send_period_ms * 1e-3
        return self.context.period

    def _command_period_s(self) -> float:
        return self._send_period_s() * self._session.receive_multiplier
