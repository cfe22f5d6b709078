"""A simulated Net F/T sensor: RDT over UDP and ``netftapi2.xml`` over HTTP, on loopback.

It behaves as the spec's faithful simulated sensor (docs/netft.md, "The simulated sensor"):
requests that are not 8 bytes with header 0x1234 are ignored; 0x0002 remembers the sender,
restarts rdt_sequence at 1 and streams (N records if sample_count = N); 0x0003 packs
``buffer_size`` records per datagram; 0x0000 stops; 0x0042 zeroes the current reading and
answers nothing; a start request from another address takes the stream over. ft_sequence
counts the device's samples at its internal rate (7000 Hz as a Net F/T, 7812 Hz as an Axia)
from power-up (``uptime_s`` before the first record), so it steps by internal rate / RDT rate
per record. HTTP serves ``/netftapi2.xml`` (the configuration: counts per unit, units, rates,
rated range, bias, ...) and ``/netftcalapi.xml`` (the calibration record), both also with
``?index=N``, and ``/comm.cgi?comrdtrate=N`` sets the rate (``302 Found``). Saturated counts
set the family's saturation bit. Faults: :class:`hg_netft_sim.faults.SimFaults`.

Two clocks:

- wall clock (``lockstep=False``, what `hg netft-sim` runs): a thread sends ``rate_hz``
  records per second of the reading last given to :meth:`SimulatedSensor.feed`;
- lockstep (``lockstep=True``, what the `netft-sim` wrench source runs beside the
  simulation): every :meth:`SimulatedSensor.feed` is one sample and sends its record at once,
  so the simulation's flange wrench of a control tick reaches the client's socket within that
  tick whatever the simulation's speed relative to the wall clock.

The reading is given in N and N·m and sent in counts of the configured units, with white noise.
"""

from __future__ import annotations

import logging
import select
import socket
import threading
import time
import urllib.parse
from http.server import BaseHTTPRequestHandler, ThreadingHTTPServer
from typing import Any, Literal

import numpy as np
from hg_netft.calibration import ForceUnit, Scale, TorqueUnit, netftapi2_xml, netftcalapi_xml
from hg_netft.codec import (
    INT32_MAX,
    INT32_MIN,
    SEQUENCE_MODULUS,
    Command,
    Device,
    Record,
    Request,
    Status,
    decode_request,
    encode_record,
    encode_request,
)
from pydantic import Field

from hg_netft_sim.faults import DatagramFaults, SimFaults
from hgcli.api import Strict, Wrench

log = logging.getLogger(__name__)

_POLL_S = 0.05  # how often the server threads look at their stop flag [s]

#: Each family's internal sample rate [Hz] (what ft_sequence counts) and product name.
INTERNAL_RATE_HZ = {"netft": 7000.0, "axia": 7812.0}
PRODUCT = {"netft": "Net F/T (simulated)", "axia": "Ethernet Axia (simulated)"}


class SimSensorConfig(Strict):
    """The simulated sensor's configuration (what its ``netftapi2.xml`` says, and its faults)."""

    counts_per_force: float = Field(1_000_000.0, gt=0.0, description="cfgcpf")
    counts_per_torque: float = Field(1_000_000.0, gt=0.0, description="cfgcpt")
    force_units: ForceUnit = Field("N", description="scfgfu")
    torque_units: TorqueUnit = Field("N-m", description="scfgtu")
    rate_hz: float = Field(1000.0, ge=1.0, le=7000.0, description="comrdtrate (wall clock)")
    buffer_size: int = Field(1, ge=1, le=40, description="comrdtbsiz: records per buffered "
                                                         "datagram")
    device: Literal["netft", "axia"] = Field(
        "netft", description="the family it behaves as: product name, internal rate (7000 or "
                             "7812 Hz) and status bits (saturation in bit 17 or bit 30)")
    uptime_s: float = Field(
        60.0, ge=0.0, le=1e7, description="how long it has been powered at the first record "
                                          "[s]: ft_sequence counts internal samples from then")
    rating: list[float] = Field([500.0, 500.0, 1000.0, 50.0, 50.0, 50.0], min_length=6,
                                max_length=6, description="cfgmr: rated range per axis, in "
                                                          "the configured units")
    serial: str = Field("FT-SIM-0001", description="calsn of netftcalapi.xml")
    force_noise: float = Field(0.05, ge=0.0, description="white noise std per sample [N]")
    torque_noise: float = Field(0.002, ge=0.0, description="white noise std per sample [N·m]")
    faults: SimFaults = SimFaults()

    def scale(self) -> Scale:
        return Scale(self.counts_per_force, self.counts_per_torque, self.force_units,
                     self.torque_units, "simulated sensor")

    @property
    def internal_rate_hz(self) -> float:
        return INTERNAL_RATE_HZ[self.device]


class SimulatedSensor:
    """The simulated sensor; ``with SimulatedSensor(cfg) as sensor:`` binds and serves.

    Args:
        config: counts per unit, units, rate, noise and faults.
        host: the address to bind (loopback).
        port: the RDT port; 0 picks a free one (tests).
        http_port: the HTTP port; 0 picks a free one.
        lockstep: one record per :meth:`feed` instead of a wall-clock stream.
        seed: of the noise and the faults.
    """

    def __init__(self, config: SimSensorConfig, host: str = "127.0.0.1", port: int = 0,
                 http_port: int = 0, lockstep: bool = False, seed: int = 0) -> None:
        self.config = config
        self.scale = config.scale()
        self.host = host
        self.lockstep = lockstep
        self.rate_hz = config.rate_hz
        self._per_count = self.scale.per_count()
        self._sigma = np.repeat([config.force_noise, config.torque_noise], 3)
        self._noisy = bool(self._sigma.any())
        self._noise = np.random.default_rng(seed)
        self._faults = DatagramFaults(config.faults, seed + 1)
        self._lock = threading.Lock()
        self._stop = threading.Event()
        self._threads: list[threading.Thread] = []
        self._reading = np.zeros(6)
        self._bias_counts = np.zeros(6, dtype=np.int64)
        self._last_counts = (0, 0, 0, 0, 0, 0)
        self._owner: tuple[str, int] | None = None
        self._streaming = False
        self._buffered = False
        self._remaining: int | None = None
        self._pending: list[bytes] = []
        self._rdt = 0
        self._records = 0  # records since the start request (what the faults count)
        self._samples = config.uptime_s * config.internal_rate_hz  # since power-up
        self._ft = int(self._samples) % SEQUENCE_MODULUS
        self._requests_seen = 0
        self._thief: socket.socket | None = None
        self.requests: list[tuple[Request, tuple[str, int]]] = []
        self.ignored_requests = 0
        self.sent_datagrams = 0
        self.http_requests = 0
        self._udp = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
        try:
            self._udp.bind((host, port))
            self._http = ThreadingHTTPServer((host, http_port), _handler(self))
        except OSError:
            self._udp.close()
            raise
        self._http.daemon_threads = True

    # -- life cycle ---------------------------------------------------------------------------
    @property
    def address(self) -> tuple[str, int]:
        """(host, RDT port)."""
        return self._udp.getsockname()[:2]  # type: ignore[no-any-return]

    @property
    def http_port(self) -> int:
        return int(self._http.server_address[1])

    def start(self) -> SimulatedSensor:
        targets = [self._serve_requests, self._http_serve]
        if not self.lockstep:
            targets.append(self._stream_on_clock)
        for target in targets:
            t = threading.Thread(target=target, name=f"netft-sim-{target.__name__}", daemon=True)
            t.start()
            self._threads.append(t)
        return self

    def close(self) -> None:
        self._stop.set()
        if self._threads:  # shutdown() waits for serve_forever(): only if it was started
            self._http.shutdown()
        for t in self._threads:
            t.join(timeout=2.0)
        self._http.server_close()
        self._udp.close()
        if self._thief is not None:
            self._thief.close()

    def __enter__(self) -> SimulatedSensor:
        return self.start()

    def __exit__(self, *exc: object) -> None:
        self.close()

    # -- the reading --------------------------------------------------------------------------
    def feed(self, wrench: Wrench) -> None:
        """The wrench the sensor now feels [N, N·m], in its frame; in lockstep, one sample."""
        with self._lock:
            self._reading = wrench.as_array().astype(float)
            if self.lockstep and self._streaming:
                self._produce()

    def xml(self) -> str:
        """``netftapi2.xml``: the active (and only) configuration."""
        cfg = self.config
        return netftapi2_xml(self.scale, self.rate_hz, cfg.buffer_size, PRODUCT[cfg.device],
                             internal_rate_hz=cfg.internal_rate_hz, rating=tuple(cfg.rating),
                             bias_counts=tuple(int(c) for c in self._bias_counts))

    def calibration_xml(self) -> str:
        """``netftcalapi.xml``: the (only) calibration record."""
        cfg = self.config
        return netftcalapi_xml(self.scale, serial=cfg.serial,
                               family="Axia" if cfg.device == "axia" else "NET",
                               rating=tuple(cfg.rating), rdt_rate_hz=self.rate_hz,
                               buffer_size=cfg.buffer_size,
                               internal_rate_hz=cfg.internal_rate_hz)

    @property
    def owner(self) -> tuple[str, int] | None:
        """The address the stream goes to."""
        return self._owner

    @property
    def streaming(self) -> bool:
        return self._streaming

    def status(self) -> dict[str, Any]:
        return {"address": f"{self.address[0]}:{self.address[1]}", "http_port": self.http_port,
                "owner": self._owner, "streaming": self._streaming, "records": self._records,
                "sent_datagrams": self.sent_datagrams, "requests": len(self.requests),
                "ignored_requests": self.ignored_requests, "http_requests": self.http_requests,
                "injected": dict(self._faults.injected)}

    # -- requests -----------------------------------------------------------------------------
    def _serve_requests(self) -> None:
        while not self._stop.is_set():
            try:
                ready, _, _ = select.select([self._udp], [], [], _POLL_S)
                if not ready:
                    continue
                data, addr = self._udp.recvfrom(2048)
            except OSError:
                return  # closed
            self._handle(data, (addr[0], addr[1]))

    def _handle(self, data: bytes, addr: tuple[str, int]) -> None:
        """Act on one datagram received from ``addr``."""
        request = decode_request(data)
        if request is None:
            self.ignored_requests += 1
            return
        self._requests_seen += 1
        if self._requests_seen <= self.config.faults.ignore_requests:
            self._faults.injected["ignore_requests"] = self._requests_seen
            return  # lost on the way
        self.requests.append((request, addr))
        with self._lock:
            if request.command in (Command.START_REALTIME, Command.START_BUFFERED,
                                   Command.START_MULTI_UNIT):
                if self._owner is not None and self._owner != addr:
                    log.info("stream taken over by %s:%d", *addr)
                self._owner = addr
                self._rdt = 0
                self._records = 0
                self._pending = []
                self._buffered = request.command == Command.START_BUFFERED
                self._remaining = request.sample_count or None
                self._streaming = True
            elif request.command == Command.STOP:
                self._streaming = False
            elif request.command == Command.SOFTWARE_BIAS:
                self._bias_counts = self._raw_counts(self._reading)
            # Other commands (threshold latch, OnRobot filter settings) change nothing here.

    # -- streaming ----------------------------------------------------------------------------
    def _stream_on_clock(self) -> None:
        t0 = time.perf_counter()
        produced = 0
        while not self._stop.is_set():
            period = 1.0 / self.rate_hz
            due = int((time.perf_counter() - t0) / period)
            if due - produced > 10:  # far behind (a loaded machine): skip, do not burst
                produced = due - 1
            while produced < due:
                produced += 1
                with self._lock:
                    if self._streaming:
                        self._produce()
            time.sleep(min(period, 0.001))

    def _raw_counts(self, reading: np.ndarray) -> np.ndarray:
        return np.rint(reading / self._per_count).astype(np.int64)

    def _produce(self) -> None:
        """One sample: its record, sent now or packed (lock held)."""
        faults = self.config.faults
        self._rdt += 1
        self._records += 1
        if faults.restart_rdt_after is not None and self._records == faults.restart_rdt_after + 1:
            self._rdt = 1
        n = self._records
        status = 0
        if faults.stall_after is not None and n > faults.stall_after:
            counts = self._last_counts  # the device stopped sampling: same sample, same number
        else:
            if faults.rewind_after is not None and n == faults.rewind_after + 1:
                self._samples = 0.0  # a device restart: counting from power-up again
            # the device samples at its internal rate; a record carries the newest sample
            self._samples += self.config.internal_rate_hz / self.rate_hz
            self._ft = int(self._samples) % SEQUENCE_MODULUS
            sample = self._reading
            if faults.forge_after is not None and n > faults.forge_after:
                sample = sample + np.asarray(faults.forge_wrench, dtype=float)
            if self._noisy:
                sample = sample + self._noise.normal(0.0, 1.0, 6) * self._sigma
            raw = (self._raw_counts(sample) - self._bias_counts).tolist()
            if max(raw) > INT32_MAX or min(raw) < INT32_MIN:  # encode_record clips the counts
                status |= Status.ERROR | Status.saturation(Device(self.config.device))
            counts = tuple(raw)
            self._last_counts = counts  # type: ignore[assignment]
        if n > faults.status_after:
            status |= faults.status
        record = Record(self._rdt, self._ft, status, counts)  # type: ignore[arg-type]
        if self._remaining is not None:
            self._remaining -= 1
            if self._remaining <= 0:
                self._streaming = False
        if faults.steal_after is not None and n == faults.steal_after + 1:
            self._steal()
        if faults.stop_after is not None and n > faults.stop_after:
            return
        self._pending.append(encode_record(record))
        if self._buffered and len(self._pending) < self.config.buffer_size and self._streaming:
            return
        datagram = b"".join(self._pending)
        self._pending = []
        for d in self._faults.apply(datagram):
            self._send(d)

    def _send(self, datagram: bytes) -> None:
        if self._owner is None:
            return
        try:
            self._udp.sendto(datagram, self._owner)
            self.sent_datagrams += 1
        except OSError as err:
            log.debug("send to %s failed: %s", self._owner, err)

    def _steal(self) -> None:
        """A second client on the same host asks for the stream (from its own address)."""
        self._thief = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
        self._thief.bind((self.host, 0))
        self._thief.sendto(encode_request(Request(Command.START_REALTIME)), self.address)

    # -- HTTP ---------------------------------------------------------------------------------
    def _http_serve(self) -> None:
        self._http.serve_forever(poll_interval=_POLL_S)


def _handler(sensor: SimulatedSensor) -> type[BaseHTTPRequestHandler]:
    class Handler(BaseHTTPRequestHandler):
        def do_GET(self) -> None:  # noqa: N802 - the http.server API
            sensor.http_requests += 1
            error = sensor.config.faults.http_error
            if error is not None:
                self.send_error(error)
                return
            url = urllib.parse.urlsplit(self.path)  # ?index=N: the one configuration
            pages = {"/netftapi2.xml": sensor.xml, "/netftcalapi.xml": sensor.calibration_xml}
            if url.path in pages:
                body = pages[url.path]().encode("utf-8")
                self.send_response(200)
                self.send_header("Content-Type", "text/xml")
                self.send_header("Content-Length", str(len(body)))
                self.end_headers()
                self.wfile.write(body)
            elif url.path == "/comm.cgi":
                query = urllib.parse.parse_qs(url.query)
                try:
                    rate = float(query["comrdtrate"][0])
                except (KeyError, ValueError):
                    self.send_error(400, "comrdtrate=N expected")
                    return
                sensor.rate_hz = min(max(rate, 1.0), 7000.0)
                self.send_response(302)
                self.send_header("Location", "/")
                self.send_header("Content-Length", "0")
                self.end_headers()
            else:
                self.send_error(404)

        def log_message(self, format: str, *args: Any) -> None:  # noqa: A002
            log.debug("http: " + format, *args)

    return Handler
