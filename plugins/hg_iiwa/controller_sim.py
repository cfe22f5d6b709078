"""A simulated KUKA Sunrise controller: the FRI controller side over UDP, for dry runs and tests.

It does what the robot's Java application and controller do (docs/fri.md, "The simulated
controller"): opens a session towards the client, sends a monitoring message every send period
from a fixed port, rates the client's answers (:class:`~hg_iiwa.sim_session.QualityPolicy`),
walks MONITORING_WAIT -> MONITORING_READY -> COMMANDING_WAIT -> COMMANDING_ACTIVE and back,
applies the client's joint targets to a robot backend and reports its measured state.

Faults to rehearse: packet loss (each direction), a fixed extra delay, reordering, a client
command mode or control mode the client must refuse, ending the overlay or closing the session
on request, a forced quality drop, arbitrary datagrams (:meth:`ControllerSim.inject`).

The robot is a :class:`~hg_iiwa.sim_backend.RobotBackend`: by default the kinematic stand-in;
``hg fri-sim`` uses ``hg_iiwa.sim_mujoco.MujocoBackend`` (this module does not import MuJoCo).
Run it in the foreground (:meth:`ControllerSim.run`) or in a thread (``with sim:``).
"""

from __future__ import annotations

import errno
import logging
import os
import queue
import select
import socket
import threading
import time
from collections import Counter
from collections.abc import Callable
from dataclasses import dataclass, field
from typing import Any, Literal

import numpy as np
from pydantic import Field, field_validator

from hgcli.config import Strict
from hgcli.errors import HgError
from hgcli.robot_model import read_limits

from .codec import (
    Framing,
    FriDecodeError,
    decode_command,
    encode_monitoring,
    framing_for,
)
from .latency import LatencyHistogram
from .messages import (
    Array,
    ClientCommandMode,
    Command,
    ControlMode,
    DriveState,
    IpoData,
    Monitoring,
    OperationMode,
    OverlayType,
    Quality,
    SafetyState,
    SessionState,
)
from .sim_backend import BackendState, KinematicBackend, RobotBackend
from .sim_session import ControllerLifecycle, QualityMeter, QualityPolicy, Transition
from .transport import enable_timestamps, receive_stamped

log = logging.getLogger(__name__)

__all__ = ["ControllerSim", "ControllerSimConfig", "SimStats"]

_U32 = 1 << 32
_RING = 4096  # send times kept to match answers

CONTROL_MODES = {"position": ControlMode.POSITION_CONTROLMODE,
                 "joint-impedance": ControlMode.JOINT_IMPEDANCE_CONTROLMODE,
                 "cartesian-impedance": ControlMode.CARTESIAN_IMPEDANCE_CONTROLMODE,
                 "none": ControlMode.NO_CONTROLMODE}
COMMAND_MODES = {"position": ClientCommandMode.POSITION, "wrench": ClientCommandMode.WRENCH,
                 "torque": ClientCommandMode.TORQUE,
                 "cartesian-pose": ClientCommandMode.CARTESIAN_POSE,
                 "none": ClientCommandMode.NO_COMMAND_MODE}
OPERATION_MODES = {"T1": OperationMode.TEST_MODE_1, "T2": OperationMode.TEST_MODE_2,
                   "AUT": OperationMode.AUTOMATIC_MODE}


class ControllerSimConfig(Strict):
    """The simulated controller (``hg fri-sim --config``); docs/fri.md lists every option."""

    host: str = Field("127.0.0.1", description="address the controller sends from")
    port: int = Field(30201, ge=0, le=65535, description="port it sends from (0: any free)")
    client_host: str = Field("127.0.0.1", description="the FRI client's address")
    client_port: int = Field(30200, ge=1, le=65535, description="the FRI client's port")
    send_period_ms: int = Field(1, ge=1, le=100, description="[ms]")
    receive_multiplier: int = Field(1, ge=0, le=100, description="0 behaves as 1")
    fri_version: Literal["1.11", "1.14", "1.15", "1.16", "2.5", "2.7"] = "1.16"
    framing: Literal["auto", "raw", "length-crc32"] = Field(
        "auto", description="auto: the version's (2.7 length + CRC-32, earlier raw)")
    control_mode: Literal["position", "joint-impedance", "cartesian-impedance", "none"] = \
        "position"
    client_command_mode: Literal["position", "wrench", "torque", "cartesian-pose", "none"] = \
        "position"
    overlay_type: Literal["joint", "cartesian"] = "joint"
    operation_mode: Literal["T1", "T2", "AUT"] = "T1"
    quality: QualityPolicy = QualityPolicy()
    abort_on_quality: bool = Field(
        True, description="False (measurements): always report EXCELLENT and only count the "
                          "commanding cycles the policy rates below GOOD")
    overlay_start_s: float | None = Field(
        0.2, ge=0.0, description="time in MONITORING_READY before the overlay starts by "
                                 "itself [s]; None: only on request")
    overlays: int = Field(1, ge=0, le=1000, description="overlays started by themselves")
    sync_cycles: int = Field(5, ge=1, le=1000, description="ipo echoes to synchronise")
    sync_timeout_s: float = Field(1.0, gt=0.0, description="[s] in COMMANDING_WAIT")
    overlay_duration_s: float | None = Field(None, gt=0.0, description="[s]; None: no limit")
    end_overlay_when_done: bool = Field(True, description="end the overlay when the "
                                                          "operator's scenario is over")
    close_after_s: float | None = Field(
        0.2, ge=0.0, description="close the session this long after the last overlay [s]; "
                                 "None: keep it open")
    loss: float = Field(0.0, ge=0.0, le=0.9, description="monitoring messages lost [0..1]")
    answer_loss: float = Field(0.0, ge=0.0, le=0.9, description="answers lost [0..1]")
    delay_ms: float = Field(0.0, ge=0.0, le=100.0, description="extra delay of messages [ms]")
    reorder: float = Field(0.0, ge=0.0, le=0.5, description="chance a message is sent after "
                                                            "the next one [0..1]")
    torque_sign: Literal[1, -1] = Field(1, description="sign the joint torques are sent with")
    check_limits: bool = Field(True, description="end the overlay on a target beyond the "
                                                 "joint ranges or speeds")
    lockstep: bool = Field(
        False, description="in COMMANDING_ACTIVE wait for the answer before the next cycle "
                           "(up to lockstep_timeout_s), so that the simulated robot does not "
                           "depend on this computer's scheduling; timeliness is still rated")
    lockstep_timeout_s: float = Field(0.5, gt=0.0, le=10.0)
    start_q_deg: list[float] | None = Field(None, min_length=7, max_length=7)
    external_torque: list[float] = Field([0.0] * 7, min_length=7, max_length=7,
                                         description="kinematic backend: [N m]")
    torque_noise: float = Field(0.0, ge=0.0, description="kinematic backend: std [N m]")
    realtime_priority: int | None = Field(
        None, ge=1, le=99, description="run the controller thread SCHED_FIFO at this priority "
                                       "(Linux; needs CAP_SYS_NICE or an rtprio limit)")
    seed: int = 0

    @field_validator("host", "client_host")
    @classmethod
    def _ipv4(cls, value: str) -> str:
        import ipaddress

        try:
            return str(ipaddress.IPv4Address(value))
        except ValueError as err:
            raise ValueError(f"{value!r} is not an IPv4 address") from err

    @property
    def framing_used(self) -> Framing:
        return framing_for(self.fri_version) if self.framing == "auto" else Framing(self.framing)


@dataclass
class SimStats:
    """What the simulated controller saw (read them from any thread).

    Attributes:
        cycles: send cycles run. sent: datagrams sent. lost_out / lost_in: dropped by the
        injected loss. reordered: messages sent after their successor. received: valid
        commands. invalid: datagrams that did not decode, by kind. foreign: datagrams from
        other senders. on_time / late: answers within / beyond the late threshold.
        unmatched: answers reflecting no recent message. missed_cycles: command cycles
        without an on-time answer (while a session is open). echoes: ipo echoes received in
        COMMANDING_WAIT. commands: joint targets applied in COMMANDING_ACTIVE.
        missing_commands: answers in COMMANDING_ACTIVE without a joint target.
        max_gap_cycles: most COMMANDING_ACTIVE send cycles between two targets, less one (0:
        a target every cycle; with receive multiplier N, N - 1). at_last_answer: active_cycles,
        missed_cycles and below_good_cycles when the last answer arrived (what follows is
        the client's silence after it stopped).
        min_quality_commanding: lowest quality sent while commanding. below_good_cycles:
        commanding cycles the quality policy rated below GOOD. rejected: the reason a
        target ended the overlay, if one did. transitions: the session's state changes.
        latency: answer latency (message sent -> answer received) [s].
    """

    cycles: int = 0
    sent: int = 0
    lost_out: int = 0
    lost_in: int = 0
    reordered: int = 0
    received: int = 0
    invalid: Counter[str] = field(default_factory=Counter)
    foreign: int = 0
    on_time: int = 0
    late: int = 0
    unmatched: int = 0
    missed_cycles: int = 0
    overruns: int = 0
    echoes: int = 0
    commands: int = 0
    missing_commands: int = 0
    max_gap_cycles: int = 0
    at_last_answer: tuple[int, int, int] = (0, 0, 0)
    active_cycles: int = 0
    min_quality_commanding: Quality | None = None
    below_good_cycles: int = 0
    rejected: str | None = None
    transitions: list[Transition] = field(default_factory=list)
    latency: LatencyHistogram = field(default_factory=LatencyHistogram)

    def summary(self) -> dict[str, Any]:
        return {
            "cycles": self.cycles, "sent": self.sent, "lost_out": self.lost_out,
            "lost_in": self.lost_in, "reordered": self.reordered, "received": self.received,
            "invalid": dict(self.invalid), "foreign": self.foreign, "on_time": self.on_time,
            "late": self.late, "unmatched": self.unmatched, "missed_cycles": self.missed_cycles,
            "overruns": self.overruns, "echoes": self.echoes, "commands": self.commands,
            "missing_commands": self.missing_commands, "max_gap_cycles": self.max_gap_cycles,
            "at_last_answer": dict(zip(("active_cycles", "missed_cycles", "below_good_cycles"),
                                       self.at_last_answer, strict=True)),
            "active_cycles": self.active_cycles,
            "min_quality_commanding": (None if self.min_quality_commanding is None
                                       else self.min_quality_commanding.name),
            "below_good_cycles": self.below_good_cycles,
            "rejected": self.rejected,
            "transitions": [f"{t.cycle}: {t.previous.name}->{t.state.name} ({t.reason})"
                            for t in self.transitions],
            "answer_latency_us": self.latency.summary_us(),
        }


class ControllerSim:
    """The simulated controller. Not thread-safe except the request methods and ``stats``.

    Args:
        config: the controller's options.
        backend: the robot (default: :class:`KinematicBackend` from the config).
    """

    def __init__(self, config: ControllerSimConfig | None = None,
                 backend: RobotBackend | None = None) -> None:
        self.cfg = cfg = config or ControllerSimConfig()
        if backend is None:
            start = None if cfg.start_q_deg is None else np.deg2rad(cfg.start_q_deg)
            backend = KinematicBackend(start, np.asarray(cfg.external_torque, dtype=float),
                                       cfg.torque_noise, cfg.seed)
        self.backend = backend
        self.framing = cfg.framing_used
        self.stats = SimStats()
        self.period_s = cfg.send_period_ms * 1e-3
        self.multiplier = max(1, cfg.receive_multiplier)
        cycles = self._cycles
        start_s = cfg.overlay_start_s
        self.lifecycle = ControllerLifecycle(
            overlay_start_cycles=None if start_s is None else cycles(start_s),
            overlays=cfg.overlays, sync_cycles=cfg.sync_cycles,
            sync_timeout_cycles=max(1, cycles(cfg.sync_timeout_s)),
            overlay_cycles=(None if cfg.overlay_duration_s is None
                            else max(1, cycles(cfg.overlay_duration_s))),
            close_after_cycles=None if cfg.close_after_s is None else cycles(cfg.close_after_s),
        )
        self.meter = QualityMeter(cfg.quality)
        late_ms = cfg.quality.late_ms
        self.late_s = (late_ms * 1e-3 if late_ms is not None
                       else self.period_s * self.multiplier)
        self._limits = read_limits()
        self._client_command_mode = COMMAND_MODES[cfg.client_command_mode]
        self._rng = np.random.default_rng(cfg.seed + 7)
        self._requests: queue.SimpleQueue[Callable[[], None]] = queue.SimpleQueue()
        self._sock: socket.socket | None = None
        self._stamped = False
        self._stop = threading.Event()
        self._thread: threading.Thread | None = None
        self._error: BaseException | None = None
        self._buf = bytearray(65536)
        self._client = (cfg.client_host, cfg.client_port)
        self._forced: tuple[Quality, int] | None = None
        self.done = threading.Event()

    def _cycles(self, seconds: float) -> int:
        return int(round(seconds / self.period_s))

    # -- socket and thread ---------------------------------------------------------------------
    def open(self) -> tuple[str, int]:
        """Bind the controller's socket; returns its (host, port).

        Raises:
            HgError: the port is in use or the address is not local.
        """
        if self._sock is None:
            sock = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
            try:
                sock.bind((self.cfg.host, self.cfg.port))
            except OSError as err:
                sock.close()
                why = ("port in use" if err.errno == errno.EADDRINUSE
                       else err.strerror or str(err))
                raise HgError(f"fri-sim: cannot bind UDP {self.cfg.host}:{self.cfg.port}: "
                              f"{why}") from err
            sock.setblocking(False)
            self._stamped = enable_timestamps(sock)
            self._sock = sock
        return self.address

    @property
    def address(self) -> tuple[str, int]:
        if self._sock is None:
            raise HgError("fri-sim: socket not open")
        host, port = self._sock.getsockname()[:2]
        return host, port

    def set_client(self, host: str, port: int) -> None:
        """Send to the client at ``host``:``port`` (call before :meth:`start`)."""
        self._client = (host, port)

    @property
    def client(self) -> tuple[str, int]:
        return self._client

    @property
    def last_target(self) -> Array:
        """The last joint target the client sent in COMMANDING_ACTIVE (or the hold) [rad]."""
        return self._to.copy()

    def start(self) -> ControllerSim:
        """Run in a background thread (binds first, so errors show here)."""
        self.open()
        self._thread = threading.Thread(target=self._run_thread, name="fri-sim", daemon=True)
        self._thread.start()
        return self

    def _run_thread(self) -> None:
        try:
            self.run()
        except BaseException as err:  # re-raised by stop()
            self._error = err

    def stop(self, timeout_s: float = 5.0) -> SimStats:
        """Stop the thread (or a foreground run); re-raises an error the thread hit."""
        self._stop.set()
        if self._thread is not None:
            self._thread.join(timeout_s)
            self._thread = None
        if self._error is not None:
            err, self._error = self._error, None
            raise err
        return self.stats

    def __enter__(self) -> ControllerSim:
        return self.start()

    def __exit__(self, *exc: object) -> None:
        self.stop()

    # -- requests (any thread) -------------------------------------------------------------------
    def start_overlay(self) -> None:
        self._requests.put(self.lifecycle.request_overlay)

    def end_overlay(self, reason: str = "overlay ended by the application") -> None:
        self._requests.put(lambda: self.lifecycle.request_end(reason))

    def close_session(self, reason: str = "session closed by the application") -> None:
        self._requests.put(lambda: self.lifecycle.request_close(reason))

    def force_quality(self, quality: Quality, cycles: int = 1) -> None:
        """Report ``quality`` for the next ``cycles`` send cycles (the overlay then aborts)."""
        def apply() -> None:
            self._forced = (quality, cycles)  # read at the next cycle
        self._requests.put(apply)

    def set_client_command_mode(self, mode: ClientCommandMode) -> None:
        def apply() -> None:
            self._client_command_mode = mode
        self._requests.put(apply)

    def inject(self, datagram: bytes) -> None:
        """Send ``datagram`` to the client from the controller's port, as is."""
        def apply() -> None:
            self._send_now(datagram)
        self._requests.put(apply)

    @property
    def state(self) -> SessionState:
        return self.lifecycle.state

    def wait_for(self, predicate: Callable[[ControllerSim], bool], timeout_s: float) -> bool:
        """Poll ``predicate(self)`` until true or ``timeout_s`` [s] pass (or the run ends)."""
        deadline = time.monotonic() + timeout_s
        while time.monotonic() < deadline:
            if predicate(self):
                return True
            if self.done.is_set() or self._error is not None:
                return predicate(self)
            time.sleep(0.002)
        return predicate(self)

    # -- the run -------------------------------------------------------------------------------
    def run(self, duration_s: float | None = None) -> SimStats:
        """Send and receive in real time until the session closes, :meth:`stop` or duration."""
        self.open()
        self._stop.clear()
        self.done.clear()
        if self.cfg.realtime_priority is not None:
            try:
                os.sched_setscheduler(0, os.SCHED_FIFO, os.sched_param(self.cfg.realtime_priority))
            except (AttributeError, OSError) as err:
                raise HgError(f"fri-sim: realtime_priority {self.cfg.realtime_priority}: "
                              f"{getattr(err, 'strerror', None) or err}") from err
        try:
            self._loop(duration_s)
        finally:
            self.backend.close()
            if self._sock is not None:
                self._sock.close()
                self._sock = None
            self.done.set()
        return self.stats

    def _loop(self, duration_s: float | None) -> None:
        st = self.stats
        T, N = self.period_s, self.multiplier
        bs = self.backend.start(T)
        self._hold = bs.q_commanded.copy()
        self._target = self._hold.copy()
        self._from = self._hold.copy()
        self._to = self._hold.copy()
        self._step_i = N
        self._last_target_cycle = 0
        self._client_seq = 0
        self._answered = -1  # highest message sequence answered
        self._on_time = np.zeros(_RING, dtype=bool)  # message answered within late_s
        # a message is judged once it can no longer be answered on time: `lag` cycles later
        lag = int(np.ceil(self.late_s / T - 1e-9)) + 1
        self._forced = None
        self._sent_at = np.zeros(_RING, dtype=np.int64)  # time.time_ns() of each send
        self._sent_seq = np.full(_RING, -1, dtype=np.int64)
        self._delayed: list[tuple[float, bytes]] = []
        self._held: bytes | None = None
        wall0_ns = time.time_ns()
        t_start = time.perf_counter()
        t_next = t_start
        reported = Quality.POOR
        k = 0
        while not self._stop.is_set():
            while True:
                try:
                    self._requests.get_nowait()()
                except queue.Empty:
                    break
            last = k - lag  # the newest message that can be judged
            if last >= 0 and last % N == N - 1:
                slots = np.arange(last - N + 1, last + 1) % _RING
                on_time = bool(self._on_time[slots].any())
                self._on_time[slots] = False
                if self.lifecycle.state is not SessionState.IDLE:
                    self.meter.add(on_time)
                    st.missed_cycles += not on_time
            previous = self.lifecycle.state
            state = self.lifecycle.step(k, reported)
            if len(self.lifecycle.transitions) != len(st.transitions):
                st.transitions = list(self.lifecycle.transitions)
            if state is SessionState.COMMANDING_WAIT and previous is not state:
                self._hold = self._target.copy()
                self._from, self._to, self._step_i = self._hold.copy(), self._hold.copy(), N
            quality = self.meter.quality
            if state.commanding and quality < Quality.GOOD:
                st.below_good_cycles += 1
            if not self.cfg.abort_on_quality:
                quality = Quality.EXCELLENT
            if self._forced is not None:
                quality, left = self._forced
                self._forced = (quality, left - 1) if left > 1 else None
            if state is SessionState.COMMANDING_ACTIVE:
                st.active_cycles += 1
                if self._step_i < N:
                    self._step_i += 1
                    self._target = self._from + (self._to - self._from) * (self._step_i / N)
                bs = self.backend.step(self._target)
                if self.backend.finished and self.cfg.end_overlay_when_done:
                    self.lifecycle.request_end("the operator's scenario is over")
            else:
                bs = self.backend.step(None)
                self._last_target_cycle = k
            if state.commanding:
                low = st.min_quality_commanding
                st.min_quality_commanding = quality if low is None else min(low, quality)
            msg = self._compose(k, state, quality, bs, wall0_ns)
            self._emit(encode_monitoring(msg, self.framing), k)
            reported = quality
            st.cycles = k + 1
            if state is SessionState.IDLE and previous is not SessionState.IDLE:
                break  # the closing message is out
            if duration_s is not None and time.perf_counter() - t_start >= duration_s:
                break
            t_next += T
            now = time.perf_counter()
            if now - t_next > 2 * T:
                st.overruns += 1
                t_next = now
            self._receive_until(t_next, k)
            if self.cfg.lockstep and state is SessionState.COMMANDING_ACTIVE:
                self._await_answer(k, t_next + self.cfg.lockstep_timeout_s)
                t_next = max(t_next, time.perf_counter())
            k += 1

    def _compose(self, k: int, state: SessionState, quality: Quality, bs: BackendState,
                 wall0_ns: int) -> Monitoring:
        cfg = self.cfg
        sign = float(cfg.torque_sign)
        sec, nanosec = divmod(wall0_ns + k * cfg.send_period_ms * 1_000_000, 1_000_000_000)
        ipo = None
        if state.commanding:
            ipo = IpoData(q_ipo=self._hold, client_command_mode=self._client_command_mode,
                          overlay_type=OverlayType[cfg.overlay_type.upper()],
                          tracking_performance=1.0)
        return Monitoring(
            sequence=k % _U32, reflected_sequence=self._client_seq, session_state=state,
            quality=quality, send_period_ms=cfg.send_period_ms,
            receive_multiplier=cfg.receive_multiplier,
            safety_state=SafetyState.NORMAL_OPERATION,
            operation_mode=OPERATION_MODES[cfg.operation_mode],
            control_mode=CONTROL_MODES[cfg.control_mode],
            drive_states=(DriveState.ACTIVE,) * 7,
            q_measured=bs.q, tau_measured=sign * bs.tau_measured,
            q_commanded=self._target if cfg.fri_version.startswith("1.") else None,
            tau_commanded=np.zeros(7), tau_external=sign * bs.tau_external,
            timestamp=(sec, nanosec), ipo=ipo,
        )

    # -- sending -------------------------------------------------------------------------------
    def _send_now(self, datagram: bytes) -> None:
        assert self._sock is not None
        try:
            self._sock.sendto(datagram, self._client)
            self.stats.sent += 1
        except OSError as err:  # e.g. no route; the client then sees nothing
            log.debug("fri-sim: send failed: %s", err)

    def _emit(self, datagram: bytes, k: int) -> None:
        cfg = self.cfg
        slot = k % _RING
        if cfg.loss and self._rng.random() < cfg.loss:
            self.stats.lost_out += 1
            return
        now = time.perf_counter()
        stamp = time.time_ns()
        if cfg.reorder and self._held is None and self._rng.random() < cfg.reorder:
            self._held = datagram
            self.stats.reordered += 1
            self._sent_seq[slot], self._sent_at[slot] = k, stamp
            return
        out = [datagram] if self._held is None else [datagram, self._held]
        self._held = None
        self._sent_seq[slot] = k
        self._sent_at[slot] = stamp + int(cfg.delay_ms * 1e6)
        if cfg.delay_ms:
            self._delayed.extend((now + cfg.delay_ms * 1e-3, d) for d in out)
        else:
            for d in out:
                self._send_now(d)

    def _flush_delayed(self, now: float) -> float:
        """Send delayed datagrams that are due; returns the next release time (or inf)."""
        if not self._delayed:
            return float("inf")
        due = [d for t, d in self._delayed if t <= now]
        self._delayed = [(t, d) for t, d in self._delayed if t > now]
        for d in due:
            self._send_now(d)
        return min((t for t, _ in self._delayed), default=float("inf"))

    # -- receiving -----------------------------------------------------------------------------
    def _receive_until(self, deadline: float, k: int) -> None:
        sock = self._sock
        assert sock is not None
        while True:
            now = time.perf_counter()
            release = self._flush_delayed(now)
            if now >= deadline:
                self._drain(sock, k)
                return
            wait = min(deadline, release) - now
            readable, _, _ = select.select([sock], [], [], max(wait, 0.0))
            if readable:
                self._drain(sock, k)

    def _await_answer(self, k: int, deadline: float) -> None:
        """Lockstep: receive until message ``k`` (or one of its command cycle) is answered."""
        sock = self._sock
        assert sock is not None
        while self._answered < k - (self.multiplier - 1) and not self._stop.is_set():
            wait = deadline - time.perf_counter()
            if wait <= 0:
                return
            readable, _, _ = select.select([sock], [], [], min(wait, 0.05))
            if readable:
                self._drain(sock, k)

    def _drain(self, sock: socket.socket, k: int) -> None:
        while True:
            try:
                n, sender, arrived, _ = receive_stamped(sock, self._buf, self._stamped)
            except (BlockingIOError, InterruptedError):
                return
            except OSError:  # e.g. ICMP port unreachable reported on some systems
                continue
            self._on_datagram(bytes(self._buf[:n]), sender, arrived, k)

    def _on_datagram(self, datagram: bytes, sender: tuple[str, int], arrived_ns: int,
                     k: int) -> None:
        st = self.stats
        if (sender[0], sender[1]) != self._client:
            st.foreign += 1
            return
        if self.cfg.answer_loss and self._rng.random() < self.cfg.answer_loss:
            st.lost_in += 1
            return
        try:
            cmd = decode_command(datagram, self.framing)
        except FriDecodeError as err:
            st.invalid[err.kind] += 1
            return
        st.received += 1
        st.at_last_answer = (st.active_cycles, st.missed_cycles, st.below_good_cycles)
        self._client_seq = cmd.sequence
        self._answered = max(self._answered, cmd.reflected_sequence)
        slot = cmd.reflected_sequence % _RING
        if self._sent_seq[slot] == cmd.reflected_sequence:
            latency = (arrived_ns - int(self._sent_at[slot])) * 1e-9
            st.latency.add(max(latency, 0.0))
            if latency <= self.late_s:
                st.on_time += 1
                self._on_time[slot] = True
            else:
                st.late += 1
        else:
            st.unmatched += 1
        self._apply(cmd, k)

    def _apply(self, cmd: Command, k: int) -> None:
        st = self.stats
        state = self.lifecycle.state
        if state is SessionState.COMMANDING_WAIT:
            if cmd.q is not None and np.allclose(cmd.q, self._hold, atol=1e-9, rtol=0.0):
                st.echoes += 1
                self.lifecycle.echo()
        elif state is SessionState.COMMANDING_ACTIVE:
            if cmd.q is None:
                st.missing_commands += 1
                return
            problem = self._violation(cmd.q) if self.cfg.check_limits else None
            if problem is not None:
                st.rejected = problem
                self.lifecycle.request_end(f"overlay aborted: {problem}")
                return
            self._from, self._to, self._step_i = self._target.copy(), cmd.q.copy(), 0
            st.commands += 1
            st.max_gap_cycles = max(st.max_gap_cycles, k - self._last_target_cycle - 1)
            self._last_target_cycle = k

    def _violation(self, q: Array) -> str | None:
        lim = self._limits
        outside = np.flatnonzero((q < lim.q_min) | (q > lim.q_max))
        if outside.size:
            i = int(outside[0])
            return f"target of joint A{i + 1} {np.degrees(q[i]):.2f} deg beyond its range"
        dt = self.period_s * self.multiplier
        fast = np.flatnonzero(np.abs(q - self._to) > lim.qdot_max * dt * 1.01)
        if fast.size:
            i = int(fast[0])
            return (f"target of joint A{i + 1} jumps {np.degrees(abs(q[i] - self._to[i])):.3f} "
                    f"deg in one {dt * 1e3:g} ms cycle, beyond its speed limit")
        return None
