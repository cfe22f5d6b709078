"""The `iiwa` robot: a KUKA LBR iiwa through FRI, as the client of a Sunrise joint overlay.

The Sunrise application on the robot opens an FRI session towards this computer and starts a
joint-position overlay on a position hold (docs/fri.md). The driver is the FRI client:

- :meth:`IiwaDriver.read` answers the controller's monitoring messages until the next one that
  wants a joint command in COMMANDING_ACTIVE, and returns it as a :class:`RobotState`:
  measured joint positions, measured and external joint torques (times ``torque_sign``, so that
  ``tau_external = J^T w_ext``), and the interpolator (ipo) position as ``q_commanded``.
- :meth:`IiwaDriver.command` checks the target against the joint ranges and speeds of the
  iiwa 7 (``hgcli.robot_model.read_limits``) and sends it as that message's answer. A target
  outside them is not sent: the robot gets the previous target (it holds) and the driver stops.
- The driver stops with a :class:`DriverError` naming the reason when the controller leaves
  COMMANDING_ACTIVE, the connection quality drops below GOOD, a safety stop is reported,
  nothing arrives for ``receive_timeout_s``, or the overlay is not one it may command
  (client command mode other than POSITION, control mode other than position control, a
  command period other than the control period). Once stopped it sends nothing more; the
  controller then ends the overlay and holds the robot.

Codec (:mod:`hg_iiwa.codec`), session (:mod:`hg_iiwa.session`) and socket
(:mod:`hg_iiwa.transport`) are separate; this module only wires them to the driver interface.
It never imports MuJoCo.
"""

from __future__ import annotations

import logging
import os
import sys
import threading
import time
from collections import Counter
from typing import Any

import numpy as np

from hgcli.errors import DriverError, SessionEndedError
from hgcli.plugin_api import PluginContext, RobotDriver, RobotState
from hgcli.robot_model import JOINT_NAMES, read_limits

from .codec import (
    Framing,
    FriDecodeError,
    decode_monitoring,
    encode_command,
    framing_for,
    sniff_framing,
)
from .latency import LatencyHistogram
from .messages import Array, Command, Monitoring, Quality, SafetyState, SessionState
from .options import IiwaConfig
from .session import ClientSession, Reaction
from .transport import Datagram, UdpTransport

log = logging.getLogger(__name__)

__all__ = ["IiwaConfig", "IiwaDriver"]

_MAX_TRANSITIONS = 64  # kept for the run summary


def _missing(msg: Monitoring) -> str | None:
    """What a commanding-state message lacks that the controller always sends, or None.

    Such a message (a truncated datagram can parse as a shorter one) is dropped and counted.
    """
    if not msg.session_state.commanding:
        return None
    if msg.ipo is None or msg.ipo.q_ipo is None:
        return f"no ipoData.jointPosition in {msg.session_state.name}"
    if msg.q_measured is None or msg.tau_measured is None or msg.tau_external is None:
        return (f"no measuredJointPosition, measuredTorque or externalTorque in "
                f"{msg.session_state.name}")
    return None


class IiwaDriver(RobotDriver):
    """The FRI client for a KUKA LBR iiwa 7 R800 in a joint-position overlay."""

    Config = IiwaConfig

    def __init__(self, config: IiwaConfig, context: PluginContext) -> None:  # type: ignore[override]
        super().__init__(config, context)
        self.cfg = config
        limits = read_limits(self.model_path)
        margin = np.deg2rad(config.joint_limit_margin_deg)
        self._q_min = limits.q_min + margin
        self._q_max = limits.q_max - margin
        self._qdot_max = limits.qdot_max * config.joint_speed_fraction
        self._fixed_framing = (None if config.fri_version == "auto"
                               else framing_for(config.fri_version))
        self._transport = UdpTransport(config.client_host, config.client_port,
                                       config.controller_host, config.controller_port)
        if context.scenario is not None:
            log.warning("the iiwa driver ignores the operator scenario %s: a simulated operator "
                        "pushes in `hg fri-sim --operator`", context.scenario)
        self._reset()

    def _reset(self) -> None:
        self._session = ClientSession(command_period_s=self.context.period)
        self._framing: Framing | None = self._fixed_framing
        self._pending: tuple[Reaction, Datagram] | None = None
        self._last_command: Array | None = None
        self._state: RobotState | None = None
        self._last_msg: Monitoring | None = None
        self._active = False
        self._ended: str | None = None
        self._dropped: Counter[str] = Counter()
        self._last_decode_error = ""
        self._superseded = 0
        self._commands = 0
        self._latency = LatencyHistogram()
        self._processing = LatencyHistogram()
        self._transitions: list[str] = []
        self._stamp0: tuple[int, int] | None = None
        self._seq0: int | None = None
        self._button = 0.0  # the record input's last value
        self._start_deadline = float("inf")
        self._carry: tuple[Reaction, Datagram] | None = None  # the first message, from _open
        self._keeper: threading.Thread | None = None
        self._keeper_stop = threading.Event()
        self._held: Array | None = None
        self._switch_interval: float | None = None

    # -- life cycle -------------------------------------------------------------------------
    def bind(self) -> tuple[str, int]:
        """Bind the FRI socket now (``open`` does it otherwise); returns the local address."""
        return self._transport.open()

    def _open(self) -> None:
        self._reset()
        self.bind()
        self._set_priority()
        self._start_deadline = time.perf_counter() + self.cfg.start_timeout_s
        try:
            self._carry = self._receive(self.cfg.connect_timeout_s)
        except BaseException:
            self._transport.close()
            self._restore_priority()
            raise
        log.info("FRI session with %s:%d: %s, framing %s", *self._transport.peer,
                 self._carry[0].state.name, self._framing.value if self._framing else "?")

    def close(self) -> None:
        self._stop_keeper()
        super().close()
        self._transport.close()  # also a socket bound by bind() but never opened

    def _close(self) -> None:
        self._transport.close()
        self._restore_priority()
        log.info("FRI client closed: %s", self.status())

    def _set_priority(self) -> None:
        prio = self.cfg.realtime_priority
        self._old_policy: tuple[int, Any] | None = None
        if prio is None:
            return
        try:
            old = (os.sched_getscheduler(0), os.sched_getparam(0))
            os.sched_setscheduler(0, os.SCHED_FIFO, os.sched_param(prio))
        except AttributeError as err:
            self._transport.close()
            raise DriverError("realtime_priority: SCHED_FIFO is not available on this "
                              "system") from err
        except OSError as err:
            self._transport.close()
            raise DriverError(f"realtime_priority {prio}: not permitted ({err.strerror}); "
                              "grant an rtprio limit (docs/fri.md) or remove the option") \
                from err
        self._old_policy = old

    def _restore_priority(self) -> None:
        old = getattr(self, "_old_policy", None)
        if old is not None:
            try:
                os.sched_setscheduler(0, old[0], old[1])
            except OSError:  # pragma: no cover - dropping priority is always allowed
                log.warning("iiwa: could not restore the scheduling policy")
            self._old_policy = None

    # -- driver interface -------------------------------------------------------------------
    def read(self) -> RobotState:
        if not self.is_open:
            raise DriverError("iiwa: read() before open()")
        self._stop_keeper()
        if self._ended is not None:
            raise (SessionEndedError if getattr(self, "_ended_cleanly", False)
                   else DriverError)(self._ended)
        if self._pending is not None:  # the loop did not command the last tick: hold
            self._answer_pending(self._last_command)
        while True:
            reaction, datagram = self._carry or self._receive(self.cfg.receive_timeout_s)
            self._carry = None
            if reaction.wants_command:
                reaction, datagram = self._drain(reaction, datagram)
                break
            if reaction.due:
                self._send(self._session.answer(reaction))
            if not self._active and time.perf_counter() > self._start_deadline:
                raise self._fail(f"no FRI overlay started within {self.cfg.start_timeout_s:g} s "
                                 f"(controller in {reaction.state.name}): start the Sunrise "
                                 "application's joint overlay")
        msg = reaction.message
        if self._last_command is None:
            assert msg.ipo is not None and msg.ipo.q_ipo is not None  # see _missing()
            self._last_command = msg.ipo.q_ipo.copy()
        self._active = True
        self._pending = (reaction, datagram)
        self._state = self._make_state(msg)
        return self._state

    def command(self, q: Array) -> None:
        self._stop_keeper()
        if self._ended is not None:
            raise (SessionEndedError if getattr(self, "_ended_cleanly", False)
                   else DriverError)(self._ended)
        if self._pending is None:
            raise DriverError("iiwa: command() without a tick to answer (call read() first)")
        target = np.asarray(q, dtype=float)
        problem = self._check(target)
        if problem is not None:
            self._answer_pending(self._last_command)  # the robot holds the last target
            raise self._fail(problem)
        self._answer_pending(target)

    def hold(self, q: Array) -> None:
        """Hold ``q`` (if it is a valid target, else the last one) until the next :meth:`read`,
        :meth:`command` or :meth:`close`: a keep-alive thread answers every message that wants
        a command with it, so that the caller may pause (plan, save) without the controller
        ending the overlay. It stops like :meth:`read` would, for the same reasons."""
        if self._ended is not None or not self._active:
            return
        self._stop_keeper()
        target = np.asarray(q, dtype=float)
        held = target if self._check(target) is None else self._last_command
        if self._pending is not None:
            self._answer_pending(held)
        self._held = held
        self._keeper_stop.clear()
        # Let the keep-alive thread take the interpreter within a fraction of a send period
        # even while the caller computes in Python (the default switch interval is 5 ms).
        self._switch_interval = sys.getswitchinterval()
        sys.setswitchinterval(min(self._switch_interval, 0.1 * self._send_period_s()))
        self._keeper = threading.Thread(target=self._keep, name="iiwa-hold", daemon=True)
        self._keeper.start()

    def _keep(self) -> None:
        """The keep-alive loop of :meth:`hold` (its own thread)."""
        silent_since = time.perf_counter()
        try:
            while not self._keeper_stop.is_set() and self._ended is None:
                got = self._poll(min(0.01, self.cfg.receive_timeout_s))
                now = time.perf_counter()
                if got is None:
                    if now - silent_since > self.cfg.receive_timeout_s:
                        raise self._fail(self._silence(self.cfg.receive_timeout_s))
                    continue
                silent_since = now
                reaction, datagram = got
                if reaction.wants_command:
                    self._pending = (reaction, datagram)
                    self._answer_pending(self._held)
                elif reaction.due:
                    self._send(self._session.answer(reaction))
        except DriverError:
            pass  # recorded by _fail(); the next read() raises it
        except Exception as err:  # noqa: BLE001 - a thread must not die silently
            self._fail(f"FRI keep-alive failed: {err}")

    def _stop_keeper(self) -> None:
        if self._keeper is None:
            return
        self._keeper_stop.set()
        self._keeper.join()
        self._keeper = None
        if self._switch_interval is not None:
            sys.setswitchinterval(self._switch_interval)
            self._switch_interval = None

    def last_state(self) -> RobotState:
        if self._state is not None:
            return self._state
        msg = self._last_msg
        if msg is None or msg.q_measured is None:
            raise DriverError("iiwa: no robot state received yet")
        return self._make_state(msg, anchor=False)

    def status(self) -> dict[str, Any]:
        host, port = self._transport.peer
        return {
            "controller": f"{host}:{port}",
            "fri_version": self.cfg.fri_version,
            "framing": self._framing.value if self._framing else None,
            "send_period_ms": self._send_period_s() * 1e3,
            "receive_multiplier": self._session.receive_multiplier,
            "received": self._session.received,
            "answered": self._session.answered,
            "commands": self._commands,
            "dropped": {"foreign": self._transport.foreign, "stale": self._session.stale,
                        **dict.copy(self._dropped)},  # atomic copy: hold()'s thread counts
            "superseded": self._superseded,
            "transitions": list(self._transitions),
            "answer_latency_us": self._latency.summary_us(),
            "processing_latency_us": self._processing.summary_us(),
            "late_answers": self._latency.count_above(self._command_period_s()),
            "ended": self._ended,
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
    def _decode(self, datagram: bytes) -> Monitoring | None:
        framing = self._framing or sniff_framing(datagram)
        try:
            msg = decode_monitoring(datagram, framing)
        except FriDecodeError as err:
            self._dropped[err.kind] += 1
            self._last_decode_error = str(err)
            return None
        missing = _missing(msg)
        if missing is not None:
            self._dropped["incomplete"] += 1
            self._last_decode_error = f"incomplete FRI datagram: {missing}"
            return None
        if self._framing is None:
            self._framing = framing
        return msg

    def _poll(self, timeout_s: float) -> tuple[Reaction, Datagram] | None:
        """The next valid, non-stale message within ``timeout_s`` [s], observed; or None."""
        deadline = time.perf_counter() + timeout_s
        while True:
            got = self._transport.receive(max(0.0, deadline - time.perf_counter()))
            if got is None:
                return None
            msg = self._decode(got.data)
            if msg is None:
                continue
            reaction = self._session.receive(msg)
            if reaction.stale:
                continue
            self._observe(reaction)
            return reaction, got

    def _receive(self, timeout_s: float) -> tuple[Reaction, Datagram]:
        got = self._poll(timeout_s)
        if got is None:
            raise self._fail(self._silence(timeout_s))
        return got

    def _drain(self, reaction: Reaction, datagram: Datagram) -> tuple[Reaction, Datagram]:
        """Newer messages already queued that want a command supersede ``reaction``."""
        while (got := self._poll(0.0)) is not None:
            if got[0].wants_command:
                self._superseded += 1
                reaction, datagram = got
        return reaction, datagram

    def _observe(self, reaction: Reaction) -> None:
        """Record the message; stop on a state, quality, safety or mode the driver cannot run."""
        msg = reaction.message
        state = reaction.state
        self._last_msg = msg
        if reaction.changed and len(self._transitions) < _MAX_TRANSITIONS:
            self._transitions.append(f"{reaction.previous.name}->{state.name}")
        if self._active and state is not SessionState.COMMANDING_ACTIVE:
            # With a good connection this is the application stopping the overlay: a normal
            # end of the session. With a bad one, the quality stopped it: a failure.
            good = msg.quality.name in ("GOOD", "EXCELLENT")
            raise self._fail(f"controller left COMMANDING_ACTIVE for {state.name} (quality "
                             f"{msg.quality.name}): the overlay has ended",
                             ended_cleanly=good)
        if reaction.previous.commanding and not state.commanding:
            raise self._fail(f"controller ended the overlay before commanding began (now "
                             f"{state.name}, quality {msg.quality.name})")
        if not state.commanding:
            return
        if reaction.refusal is not None:
            if reaction.due:
                self._send(self._session.answer(reaction))  # the header only
            raise self._fail(reaction.refusal)
        if msg.quality < Quality.GOOD:
            raise self._fail(f"FRI connection quality {msg.quality.name} is below GOOD in "
                             f"{state.name}")
        if msg.safety_state not in (None, SafetyState.NORMAL_OPERATION):
            raise self._fail(f"controller reports {msg.safety_state.name} in {state.name}")
        if state is SessionState.COMMANDING_WAIT and msg.ipo is not None:
            self._last_command = msg.ipo.q_ipo

    def _silence(self, timeout_s: float) -> str:
        host, port = self._transport.peer
        text = f"no FRI datagram from {host}:{port} for {timeout_s:g} s"
        if self._session.received == 0:
            local = self._transport.address[1]
            text += (f" (is the Sunrise application running and sending to this computer's "
                     f"port {local}?)")
        else:
            text += f" (controller was in {self._session.state.name})"
        if self._transport.foreign:
            fh, fp = self._transport.last_foreign or ("?", 0)
            text += (f"; ignored {self._transport.foreign} datagram(s) from other senders, last "
                     f"{fh}:{fp}: check controller_host and controller_port")
        bad = sum(self._dropped.values())
        if bad:
            text += (f"; {bad} datagram(s) could not be decoded, last: "
                     f"{self._last_decode_error} (check fri_version)")
        return text

    # -- answering ----------------------------------------------------------------------------
    def _send(self, cmd: Command) -> int:
        return self._transport.send(encode_command(cmd, self._framing or Framing.RAW))

    def _answer_pending(self, q: Array | None) -> None:
        assert self._pending is not None
        reaction, datagram = self._pending
        self._pending = None
        target = q if q is not None else self._last_command
        sent = self._send(self._session.answer(reaction, target))
        self._latency.add((sent - datagram.arrived_ns) * 1e-9)
        self._processing.add((sent - datagram.returned_ns) * 1e-9)
        self._commands += 1
        self._last_command = target

    def _check(self, q: Array) -> str | None:
        """Why ``q`` [rad] must not be sent, or None: shape, joint ranges, joint speeds."""
        if q.shape != (7,) or not np.isfinite(q).all():
            return f"joint command must be 7 finite values [rad], got {np.asarray(q).tolist()}"
        in_range = (q >= self._q_min).all() and (q <= self._q_max).all()
        dt = self._command_period_s()
        last = self._last_command
        if in_range and (last is None or (np.abs(q - last) <= self._qdot_max * dt).all()):
            return None
        outside = np.flatnonzero((q < self._q_min) | (q > self._q_max))
        if outside.size:
            i = int(outside[0])
            return (f"joint command {JOINT_NAMES[i]} = {np.degrees(q[i]):.2f} deg is outside "
                    f"[{np.degrees(self._q_min[i]):.1f}, {np.degrees(self._q_max[i]):.1f}] deg "
                    f"(joint range less {self.cfg.joint_limit_margin_deg:g} deg)")
        assert last is not None
        speed = np.abs(q - last) / dt
        i = int(np.flatnonzero(speed > self._qdot_max)[0])
        return (f"joint command {JOINT_NAMES[i]} moves {np.degrees(abs(q[i] - last[i])):.3f} deg "
                f"in {dt * 1e3:g} ms: {np.degrees(speed[i]):.0f} deg/s > "
                f"{np.degrees(self._qdot_max[i]):.0f} deg/s")

    def _fail(self, reason: str, ended_cleanly: bool = False) -> DriverError:
        """Stop commanding for good; the error to raise."""
        self._ended = reason
        self._ended_cleanly = ended_cleanly
        self._pending = None
        log.info("iiwa: stopped: %s", reason)  # the caller shows the reason
        return SessionEndedError(reason) if ended_cleanly else DriverError(reason)

    # -- state --------------------------------------------------------------------------------
    def _send_period_s(self) -> float:
        msg = self._last_msg
        if msg is not None and msg.send_period_ms:
            return msg.send_period_ms * 1e-3
        return self.context.period

    def _command_period_s(self) -> float:
        return self._send_period_s() * self._session.receive_multiplier

    def _make_state(self, msg: Monitoring, anchor: bool = True) -> RobotState:
        # Time 0 is the first state read() returns; the controller's time stamp, else its
        # message counter.
        if self._seq0 is None:
            if not anchor:
                return self._state_at(msg, 0.0)
            self._seq0, self._stamp0 = msg.sequence, msg.timestamp
        if msg.timestamp is not None and self._stamp0 is not None:
            t = (msg.timestamp[0] - self._stamp0[0]) + 1e-9 * (msg.timestamp[1] - self._stamp0[1])
        else:
            t = ((msg.sequence - self._seq0) % (1 << 32)) * self._send_period_s()
        return self._state_at(msg, t)

    def _state_at(self, msg: Monitoring, t: float) -> RobotState:
        sign = float(self.cfg.torque_sign)
        zeros = np.zeros(7)
        q_ipo = msg.ipo.q_ipo if msg.ipo is not None else None
        events: tuple[str, ...] = ()
        if self.cfg.record_input is not None:
            value = dict(msg.io).get(self.cfg.record_input)
            if value is not None:
                if value > 0.5 >= self._button:
                    events = ("record",)
                self._button = value
        return RobotState(
            time=t,
            q=msg.q_measured.copy() if msg.q_measured is not None else zeros,
            tau_measured=sign * (msg.tau_measured if msg.tau_measured is not None else zeros),
            tau_external=sign * (msg.tau_external if msg.tau_external is not None else zeros),
            q_commanded=None if q_ipo is None else q_ipo.copy(),
            events=events,
        )
