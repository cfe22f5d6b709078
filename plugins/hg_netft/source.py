"""The `netft` wrench source: an ATI Net F/T (Axia, Schunk FTN, OnRobot HEX) over RDT/UDP.

The source only ever talks to the sensor at ``host``; a simulated sensor is the separate
source `netft-sim` (plugin ``hg_netft_sim``), which subclasses this one through two hooks,
:meth:`NetFTSource._endpoint` and :meth:`NetFTSource._pump`.

Life cycle: the connection is made in :meth:`NetFTSource.bind`, when the robot is known: the
configuration from ``netftapi2.xml`` over HTTP (or the scale of ``[scale]`` in the config),
whose RDT rate ``comrdtrate`` is compared with the control rate (a warning below twice it, a
refusal below it unless ``allow_slow_rdt``), a UDP socket, a start request (0x0002) repeated
with back-off until the first record arrives or ``timeout`` passes; then a hardware bias only
if ``hardware_bias = true``. Each :meth:`read`
drains the socket and uses the newest record; a tick without a new record reuses the last one
(``fresh = False``) up to ``max_missed_ticks`` ticks in a row, and the next one raises
:class:`StreamStoppedError`: the loop holds the robot and ends the run with the reason. A new
record whose force or moment differs from the last one used by more than ``max_force_jump`` or
``max_torque_jump`` (a step no hand or tool makes between two records: a fault, an impact, or a
record forged from the sensor's address, which RDT cannot tell apart) raises
:class:`ImplausibleWrenchError` the same way, before it is used. Closing sends a stop request
(0x0000).

Frames: the sensor reports the wrench the tool exerts on it, in its own measurement frame,
moment about that frame's origin, which is what hgcli's wrench sources deliver. The tool
config's ``[sensor]`` pose is that frame in the flange frame: the reading is delivered as it
is, and the sensor-to-flange offset and rotation enter through the kinematics
(``R_base_sensor``, ``p_base_sensor``) before the gravity compensation of eq. (1)-(6). A tool
transform configured in the sensor itself moves its reporting frame: the tool config must then
give that frame. See docs/netft.md.
"""

from __future__ import annotations

import logging
import time
from typing import Any, ClassVar, Literal

import numpy as np
from pydantic import Field

from hg_netft.calibration import ForceUnit, Scale, SensorConfig, TorqueUnit
from hg_netft.codec import Command, Device, Record, Request, Status
from hg_netft.http import fetch_sensor_config
from hg_netft.stream import StreamTracker
from hg_netft.tare import tare_restoring_wrench
from hg_netft.transport import RdtSocket
from hgcli.api import (
    KinematicsSnapshot,
    PluginContext,
    RobotDriver,
    RobotState,
    Strict,
    Wrench,
    WrenchSample,
    WrenchSource,
    WrenchSourceError,
)

log = logging.getLogger(__name__)


#: The largest change of the wrench from one record used to the next that a hand or a tool
#: can make (``max_force_jump``, ``max_torque_jump``): a fast hand changes its force by a few
#: thousand N/s, a few N in a millisecond; 20 N between two records at the 1 kHz control rate
#: is 20 kN/s. A larger step is a fault (a loose cable, a sensor fault, an impact) or a record
#: that is not the sensor's (a forged one from its address): the robot holds (docs/netft.md).
DEFAULT_FORCE_JUMP_N = 20.0
DEFAULT_TORQUE_JUMP_NM = 2.0
#: What the options may be set to at most: beyond, the check would never trip on a person
#: (the watchdog's ``max_hand_force`` and ``max_hand_torque`` bounds).
MAX_FORCE_JUMP_N = 300.0
MAX_TORQUE_JUMP_NM = 50.0


class ImplausibleWrenchError(WrenchSourceError):
    """Two consecutive records differ by more than a hand or a tool can change the wrench."""


def wrench_jump(previous: Wrench, current: Wrench) -> tuple[float, float]:
    """The change from ``previous`` to ``current``: |Δf| [N] and |Δτ| [N·m]."""
    return (float(np.linalg.norm(current.force - previous.force)),
            float(np.linalg.norm(current.torque - previous.torque)))


class ScaleOverride(Strict):
    """Counts per unit and units given in the config, for when the sensor's HTTP is blocked."""

    counts_per_force: float = Field(gt=0.0, description="cfgcpf: counts per force unit")
    counts_per_torque: float = Field(gt=0.0, description="cfgcpt: counts per torque unit")
    force_units: ForceUnit = Field(description="scfgfu, e.g. N, lbf, kN")
    torque_units: TorqueUnit = Field(description="scfgtu, e.g. N-m, N-mm, lbf-in")

    def scale(self) -> Scale:
        return Scale(self.counts_per_force, self.counts_per_torque, self.force_units,
                     self.torque_units, "config [scale]")


class NetFTConfig(Strict):
    """Options of the `netft` wrench source (``--wrench-config FILE``, docs/netft.md)."""

    host: str = Field("192.168.1.1", description="the sensor's address (ATI's factory default)")
    port: int = Field(49152, ge=1, le=65535, description="RDT (UDP) port")
    http_port: int = Field(80, ge=1, le=65535, description="HTTP port of netftapi2.xml")
    timeout: float = Field(1.0, gt=0.0, le=60.0,
                           description="start-up: HTTP request and first record [s]")
    start_retry: float = Field(0.05, gt=0.0, le=10.0,
                               description="start-up: resend the start request after this long "
                                           "without a record, doubling each time up to "
                                           "0.4 s, until timeout [s]")
    allow_slow_rdt: bool = Field(False, description="run even when the sensor's RDT rate "
                                                    "(comrdtrate) is below the control rate")
    device: Literal["auto", "netft", "axia"] = Field(
        "auto", description="the sensor's family, for the names of its status bits; auto: "
                            "from prodname in netftapi2.xml")
    receive_timeout: float = Field(0.0005, ge=0.0, le=0.1,
                                   description="per tick: wait for a new record when none is "
                                               "queued [s]")
    max_missed_ticks: int = Field(1, ge=0, le=100,
                                  description="ticks in a row that may reuse the last record; "
                                              "one more ends the run")
    hardware_bias: bool = Field(False, description="zero the sensor (0x0042) at start-up and "
                                                   "compensate the tool weight hidden in it")
    bias_settle: float = Field(0.1, ge=0.0, le=5.0,
                               description="records discarded after the hardware bias [s]")
    warning_bits: int = Field(Status.MONITOR_CONDITION, ge=0, lt=1 << 31,
                              description="status bits that are warnings only (bit 31 aside)")
    scale: ScaleOverride | None = Field(None, description="skip HTTP: counts per unit, units")
    max_force_jump: float = Field(
        DEFAULT_FORCE_JUMP_N, gt=0.0, le=MAX_FORCE_JUMP_N,
        description="a new record whose force differs from the last one used by more than "
                    "this is implausible: the robot holds and the run ends [N]")
    max_torque_jump: float = Field(
        DEFAULT_TORQUE_JUMP_NM, gt=0.0, le=MAX_TORQUE_JUMP_NM,
        description="the same for the moment [N·m]")


class NoSensorError(WrenchSourceError):
    """No record arrived after the start requests."""


class SlowStreamError(WrenchSourceError):
    """The sensor's RDT rate is below the control rate."""

#: The longest interval between two start requests [s].
_MAX_RETRY_S = 0.4


class StreamStoppedError(WrenchSourceError):
    """The stream stopped or stalled while running."""


class LatencyLog:
    """The last ``capacity`` latencies from a record's arrival to its use [ns]."""

    def __init__(self, capacity: int = 1 << 16) -> None:
        self._ns = np.zeros(capacity, dtype=np.int64)
        self.count = 0

    def add(self, ns: int) -> None:
        self._ns[self.count % len(self._ns)] = ns
        self.count += 1

    def values_us(self) -> np.ndarray:
        return self._ns[: min(self.count, len(self._ns))] / 1e3

    def summary(self) -> dict[str, float]:
        us = self.values_us()
        if len(us) == 0:
            return {}
        return {"median_us": float(np.median(us)), "p99_us": float(np.percentile(us, 99)),
                "max_us": float(us.max()), "samples": int(len(us))}


class NetFTSource(WrenchSource):
    """Reads an RDT sensor; delivers the wrench in the tool config's sensor frame [N, N·m]."""

    name: ClassVar[str] = "netft"
    Config = NetFTConfig

    def __init__(self, config: NetFTConfig, context: PluginContext) -> None:  # type: ignore[override]
        super().__init__(config, context)
        self.cfg = config
        self.tool = context.tool.parameters()
        self.tracker = StreamTracker(config.warning_bits, restart_is_fatal=config.hardware_bias)
        self.sensor_config: SensorConfig | None = None
        self.start_requests = 0
        self.latency = LatencyLog()
        self.scale: Scale | None = None
        self._sock: RdtSocket | None = None
        self._last: Record | None = None
        self._last_time = 0.0
        self._offset: Wrench | None = None  # restores what a hardware bias hid
        self._bias_pose_pending = False
        self._missed = 0
        self.missed_ticks = 0
        self.max_missed_in_row = 0
        self.largest_jump = (0.0, 0.0)  # of the force [N] and moment [N·m], record to record

    # -- life cycle ---------------------------------------------------------------------------
    def bind(self, robot: RobotDriver) -> None:
        """Connect (see the module docstring); blocks up to ``timeout`` for the first record.

        Raises:
            SensorHttpError: the XML cannot be read and there is no ``[scale]``.
            UnknownUnitError: a unit string the driver cannot convert.
            NoSensorError: no record within ``timeout`` of the start request.
        """
        super().bind(robot)
        if self._sock is not None:
            return
        host, port, http_port = self._endpoint(robot)
        sensor = (SensorConfig(self.cfg.scale.scale()) if self.cfg.scale is not None
                  else fetch_sensor_config(host, http_port, self.cfg.timeout))
        self.sensor_config = sensor
        self.scale = sensor.scale
        device = sensor.device if self.cfg.device == "auto" else Device(self.cfg.device)
        self.tracker.device = device
        self._check_rate(sensor.rdt_rate_hz)
        self._sock = RdtSocket(host, port)
        self._start_stream(http_ok=self.cfg.scale is None)
        if self.cfg.hardware_bias:
            self._hardware_bias()
        log.info("%s: streaming from %s:%d, scale from %s", self.name, host, port,
                 self.scale.source)

    def _check_rate(self, rdt_rate_hz: float | None) -> None:
        """Compare the sensor's RDT rate [Hz] with the control rate (a hook: a sensor that
        sends one record per control tick by construction has nothing to compare).

        Raises:
            SlowStreamError: below the control rate, unless ``allow_slow_rdt``.
        """
        control_hz = 1.0 / self.context.period
        if rdt_rate_hz is None:
            log.info("%s: the RDT rate is unknown (no netftapi2.xml): not compared with the "
                     "control rate of %g Hz", self.name, control_hz)
            return
        advice = (f"set the sensor's RDT rate to at least {2 * control_hz:g} Hz "
                  f"(comm.cgi?comrdtrate={int(2 * control_hz)}, or its web page)")
        if rdt_rate_hz < control_hz and not self.cfg.allow_slow_rdt:
            raise SlowStreamError(
                f"the sensor streams {rdt_rate_hz:g} records/s (comrdtrate), fewer than the "
                f"{control_hz:g} control ticks/s: most ticks would reuse an old reading; "
                f"{advice}, or allow_slow_rdt = true")
        if rdt_rate_hz < 2 * control_hz:
            log.warning("%s: the sensor streams %g records/s (comrdtrate), less than twice the "
                        "control rate of %g Hz: ticks without a new record will happen "
                        "(max_missed_ticks = %d); %s", self.name, rdt_rate_hz, control_hz,
                        self.cfg.max_missed_ticks, advice)

    def _endpoint(self, robot: RobotDriver) -> tuple[str, int, int]:
        """The sensor's (host, RDT port, HTTP port): the configured ones (a hook, see the
        module docstring)."""
        return self.cfg.host, self.cfg.port, self.cfg.http_port

    def _close(self) -> bool:
        """Send the stop request and close the socket; False if the stop could not be sent."""
        stopped = True
        if self._sock is not None:
            try:
                self._sock.send(Request(Command.STOP))
            except WrenchSourceError as err:
                log.warning("%s: the stop request was not sent: %s", self.name, err)
                stopped = False
            self._sock.close()
            self._sock = None
        if any(self.tracker.counters.as_dict()[k] for k in ("dropped", "stale", "truncated",
                                                            "oversized", "ft_stalls")):
            log.warning("%s stream faults: %s", self.name, self.tracker.counters.as_dict())
        return stopped

    @property
    def last_record(self) -> Record | None:
        """The newest record used (its sequence numbers, status and counts)."""
        return self._last

    @property
    def local_address(self) -> tuple[str, int] | None:
        """The source's own UDP address, where the sensor sends; None before bind."""
        return self._sock.local_address if self._sock is not None else None

    # -- reading ------------------------------------------------------------------------------
    def read(self, state: RobotState, kin: KinematicsSnapshot) -> WrenchSample:
        if self._sock is None or self._last is None:
            raise WrenchSourceError("the netft source is read before bind(robot) connected it")
        if self._bias_pose_pending:
            # The robot has not moved since the bias was taken in bind(): this is its pose.
            self._offset = tare_restoring_wrench(kin.R_base_sensor, self.tool)
            self._bias_pose_pending = False
        self._pump()
        got = self._receive(self.cfg.receive_timeout)
        if got is None:
            self._missed += 1
            self.missed_ticks += 1
            self.max_missed_in_row = max(self.max_missed_in_row, self._missed)
            if self._missed > self.cfg.max_missed_ticks:
                raise StreamStoppedError(self._why_stopped())
            return WrenchSample(self._wrench(self._last), self._last_time, fresh=False)
        self._missed = 0
        record, arrival_ns = got
        wrench = self._wrench(record)
        self._check_jump(record, wrench)
        self._last, self._last_time = record, state.time
        sample = WrenchSample(wrench, state.time)
        self.latency.add(time.time_ns() - arrival_ns)
        return sample

    def _check_jump(self, record: Record, wrench: Wrench) -> None:
        """Compare ``wrench`` (of the new ``record``) with the last record's.

        Raises:
            ImplausibleWrenchError: the force changed by more than ``max_force_jump`` or the
                moment by more than ``max_torque_jump``.
        """
        assert self._last is not None
        force, torque = wrench_jump(self._wrench(self._last), wrench)
        self.largest_jump = (max(self.largest_jump[0], force), max(self.largest_jump[1], torque))
        if force <= self.cfg.max_force_jump and torque <= self.cfg.max_torque_jump:
            return
        what = (f"force changed by {force:.1f} N (max_force_jump {self.cfg.max_force_jump:g} N)"
                if force > self.cfg.max_force_jump else
                f"moment changed by {torque:.2f} N·m (max_torque_jump "
                f"{self.cfg.max_torque_jump:g} N·m)")
        raise ImplausibleWrenchError(
            f"implausible reading: the {what} from record {self._last.rdt_sequence} to "
            f"{record.rdt_sequence}: a sensor fault, an impact, or a record that is not the "
            "sensor's (RDT is not authenticated: the sensor's network must be trusted)")

    def _wrench(self, record: Record) -> Wrench:
        assert self.scale is not None
        w = self.scale.to_wrench(record.counts)
        if self._offset is not None:
            w = Wrench(w.force + self._offset.force, w.torque + self._offset.torque)
        return w

    def _pump(self) -> None:
        """Run before each receive: nothing for a real sensor, which streams on its own clock
        (a hook, see the module docstring)."""

    def _receive(self, wait: float) -> tuple[Record, int] | None:
        """Drain the socket; the newest new record and its arrival [ns], waiting up to ``wait``
        [s] for one if none is queued."""
        assert self._sock is not None
        deadline = time.perf_counter() + wait
        while True:
            newest = None
            for arrival in self._sock.drain():
                record = self.tracker.feed(arrival.data)
                if record is not None:
                    newest = (record, arrival.arrival_ns)
            if newest is not None:
                return newest
            remaining = deadline - time.perf_counter()
            if remaining <= 0 or not self._sock.wait(remaining):
                return None

    def _record_by(self, deadline: float) -> tuple[Record, int] | None:
        """The first new record before ``deadline`` (``time.perf_counter``), or None."""
        assert self._sock is not None
        while True:
            self._pump()
            got = self._receive(min(0.01, max(deadline - time.perf_counter(), 0.0)))
            if got is not None or time.perf_counter() >= deadline:
                return got

    def _wait_for_record(self, what: str) -> tuple[Record, int]:
        got = self._record_by(time.perf_counter() + self.cfg.timeout)
        if got is None:
            raise NoSensorError(self._no_record(what, 1))
        return got

    def _no_record(self, what: str, requests: int, http_ok: bool = False) -> str:
        """Why no record came, in one line, from what did arrive."""
        assert self._sock is not None
        ip, port = self._sock.peer
        c = self.tracker.counters
        text = (f"no RDT record from {ip}:{port} within {self.cfg.timeout:g} s of the {what}"
                + (f" (sent {requests} times)" if requests > 1 else ""))
        if self._sock.foreign:
            return (f"{text}: {self._sock.foreign} datagram(s) came from other addresses, last "
                    f"{self._sock.last_foreign_text}: check host and port")
        if c.truncated or c.oversized:
            return (f"{text}: {c.datagrams} datagram(s) came from the sensor but none held a "
                    f"whole record ({c.truncated} truncated, {c.oversized} oversized)")
        if c.stale:
            return f"{text}: {c.stale} record(s) came but none newer than the last one used"
        if http_ok:
            return (f"{text}: the sensor answers HTTP but sends nothing over UDP: check the "
                    f"port ({port}) and that no firewall blocks UDP {port} on this computer")
        return (f"{text}: nothing arrived: no sensor at that address, or it does not stream "
                f"(check host, port and that UDP {port} is not blocked)")

    def _start_stream(self, http_ok: bool = False) -> None:
        """Send the start request, again with back-off (``start_retry``, doubling, at most
        0.4 s) while no record comes, until ``timeout``: one lost datagram is not the end."""
        assert self._sock is not None
        self.tracker.reset()
        deadline = time.perf_counter() + self.cfg.timeout
        interval = self.cfg.start_retry
        requests = 0
        while True:
            self._sock.send(Request(Command.START_REALTIME))
            requests += 1
            self.start_requests += 1
            got = self._record_by(min(deadline, time.perf_counter() + interval))
            if got is not None:
                break
            if time.perf_counter() >= deadline:
                raise NoSensorError(self._no_record("start request", requests, http_ok))
            interval = min(2 * interval, _MAX_RETRY_S)
        if requests > 1:
            log.info("%s: the stream started after %d start requests", self.name, requests)
        self._last = got[0]
        self._last_time = self.robot.last_state().time

    def _hardware_bias(self) -> None:
        """Zero the sensor now, then discard ``bias_settle`` s of records (pre-bias ones)."""
        assert self._sock is not None
        self._sock.send(Request(Command.SOFTWARE_BIAS))
        end = time.perf_counter() + self.cfg.bias_settle
        while time.perf_counter() < end:
            self._pump()
            self._receive(min(0.005, max(end - time.perf_counter(), 0.0)))
        self._last, _ = self._wait_for_record("hardware bias")
        self._bias_pose_pending = True

    def _why_stopped(self) -> str:
        assert self._sock is not None
        ip, port = self._sock.peer
        t = self.tracker
        if t.stalled_run:
            return (f"sensor at {ip}:{port} stalled: ft_sequence stuck at {t.last_ft} for "
                    f"{t.stalled_run} records")
        stale = f"; {t.counters.stale} stale records so far" if t.counters.stale else ""
        if t.counters.rdt_restarts:
            stale += (f"; rdt_sequence started again {t.counters.rdt_restarts} time(s) while "
                      "records came")
        return (f"no new RDT record from {ip}:{port} for {self._missed} control ticks after "
                f"rdt_sequence {t.last_rdt}{stale}: the stream stopped (sensor stopped or "
                "unpowered, network down, or another client took the stream: a start request "
                "from another address takes it over)")

    def status(self) -> dict[str, Any]:
        scale = self.scale
        peer = self._sock.peer if self._sock is not None else (self.cfg.host, self.cfg.port)
        out: dict[str, Any] = {
            "sensor": f"{peer[0]}:{peer[1]}",
            "scale": None if scale is None else {
                "counts_per_force": scale.counts_per_force,
                "counts_per_torque": scale.counts_per_torque,
                "force_units": scale.force_units, "torque_units": scale.torque_units,
                "source": scale.source},
            "hardware_bias": self.cfg.hardware_bias,
            "device": self.tracker.device.value,
            "product": None if self.sensor_config is None else self.sensor_config.product,
            "rdt_rate_hz": None if self.sensor_config is None else self.sensor_config.rdt_rate_hz,
            "start_requests": self.start_requests,
            **self.tracker.counters.as_dict(),
            "foreign": self._sock.foreign if self._sock is not None else 0,
            "missed_ticks": self.missed_ticks,
            "max_missed_in_row": self.max_missed_in_row,
            "largest_jump": {"force_N": self.largest_jump[0], "torque_Nm": self.largest_jump[1]},
            "latency_us": self.latency.summary(),
            "kernel_timestamps": bool(self._sock and self._sock.kernel_timestamps),
        }
        return out

