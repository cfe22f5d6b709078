"""The simulated controller's UDP socket, with the network faults it can inject.

Sends to one client address from a fixed port; loses, delays or reorders outgoing messages on
request; remembers when each message left so that answers can be timed; hands every received
datagram over with its arrival time (kernel time stamps where available). Waiting uses
``select`` (microsecond timeouts; a socket timeout would round up to milliseconds).
"""

from __future__ import annotations

import logging
import select
import socket
import time
from collections.abc import Callable

import numpy as np
from hg_iiwa.transport import BindError, bind_udp, receive_stamped

from hgcli.api import HgError

from .sim_stats import SimStats

log = logging.getLogger(__name__)

__all__ = ["SimLink"]

_RING = 4096  # send times kept to match answers

#: ``handle(datagram, sender, arrived_ns)`` for each datagram received.
Handler = Callable[[bytes, tuple[str, int], int], None]


class SimLink:
    """The controller's socket.

    Args:
        host, port: where the controller sends from (port 0: any free one).
        client: (host, port) of the FRI client.
        loss: chance an outgoing message is lost.
        delay_ms: extra delay of every outgoing message [ms].
        reorder: chance a message is held back and sent after the next one.
        stats: counters to update (sent, lost_out, reordered).
        rng: the random generator of the faults.
    """

    def __init__(self, host: str, port: int, client: tuple[str, int], stats: SimStats,
                 rng: np.random.Generator, loss: float = 0.0, delay_ms: float = 0.0,
                 reorder: float = 0.0) -> None:
        self.local = (host, port)
        self.client = client
        self.stats = stats
        self.rng = rng
        self.loss = loss
        self.delay_ns = int(delay_ms * 1e6)
        self.reorder = reorder
        self._sock: socket.socket | None = None
        self._address: tuple[str, int] = ("", 0)  # as bound by open()
        self._stamped = False
        self._buf = bytearray(65536)
        self._sent_seq = np.full(_RING, -1, dtype=np.int64)
        self._sent_ns = np.zeros(_RING, dtype=np.int64)
        self._delayed: list[tuple[int, bytes]] = []  # (release time.time_ns(), datagram)
        self._held: bytes | None = None

    # -- socket ---------------------------------------------------------------------------------
    def open(self) -> tuple[str, int]:
        """Bind (once); returns the bound (host, port).

        Raises:
            HgError: the port is in use or the address is not local.
        """
        if self._sock is None:
            try:
                sock, self._address, self._stamped = bind_udp(self.local)
            except BindError as err:
                raise HgError(f"fri-sim: {err}") from err
            sock.setblocking(False)
            self._sock = sock
        return self.address

    def close(self) -> None:
        sock, self._sock = self._sock, None  # no longer open before the descriptor goes
        if sock is not None:
            sock.close()

    @property
    def address(self) -> tuple[str, int]:
        """The bound (host, port), as bound at :meth:`open` (no system call: a thread that
        asks while another closes the link gets the address or "not open", never EBADF)."""
        if self._sock is None:
            raise HgError("fri-sim: socket not open")
        return self._address

    # -- sending ---------------------------------------------------------------------------------
    def send_now(self, datagram: bytes) -> None:
        """Send as is, no faults."""
        assert self._sock is not None
        try:
            self._sock.sendto(datagram, self.client)
            self.stats.sent += 1
        except OSError as err:  # e.g. no route: the client then sees nothing
            log.debug("fri-sim: send failed: %s", err)

    def emit(self, datagram: bytes, seq: int) -> None:
        """Send message ``seq`` through the injected faults and note when it left."""
        if self.loss and self.rng.random() < self.loss:
            self.stats.lost_out += 1
            return
        now = time.time_ns()
        slot = seq % _RING
        self._sent_seq[slot] = seq
        if self.reorder and self._held is None and self.rng.random() < self.reorder:
            self._held = datagram  # goes out after the next message
            self._sent_ns[slot] = now
            self.stats.reordered += 1
            return
        out = [datagram] if self._held is None else [datagram, self._held]
        self._held = None
        self._sent_ns[slot] = now + self.delay_ns
        if self.delay_ns:
            self._delayed.extend((now + self.delay_ns, d) for d in out)
        else:
            for d in out:
                self.send_now(d)

    def sent_ns(self, seq: int) -> int | None:
        """When message ``seq`` left (``time.time_ns``), if it is recent and was sent."""
        slot = seq % _RING
        return int(self._sent_ns[slot]) if self._sent_seq[slot] == seq else None

    def _flush_delayed(self) -> float:
        """Send the delayed messages that are due; seconds until the next one (or inf)."""
        if not self._delayed:
            return float("inf")
        now = time.time_ns()
        for _, d in [x for x in self._delayed if x[0] <= now]:
            self.send_now(d)
        self._delayed = [x for x in self._delayed if x[0] > now]
        return min((t - now for t, _ in self._delayed), default=float("inf")) * 1e-9

    # -- receiving -------------------------------------------------------------------------------
    def receive_until(self, deadline: float, handle: Handler,
                      done: Callable[[], bool] | None = None) -> None:
        """Hand datagrams to ``handle`` until ``deadline`` (``time.perf_counter`` [s]), or
        until ``done()`` is true; also sends delayed messages when they are due."""
        sock = self._sock
        assert sock is not None
        while True:
            release = self._flush_delayed()
            now = time.perf_counter()
            if now >= deadline or (done is not None and done()):
                self._drain(sock, handle)
                return
            readable, _, _ = select.select([sock], [], [], max(min(deadline - now, release), 0.0))
            if readable:
                self._drain(sock, handle)

    def _drain(self, sock: socket.socket, handle: Handler) -> None:
        while True:
            try:
                n, sender, arrived, _ = receive_stamped(sock, self._buf, self._stamped)
            except (BlockingIOError, InterruptedError):
                return
            except OSError:  # e.g. an ICMP "port unreachable" reported on some systems
                continue
            handle(bytes(self._buf[:n]), (sender[0], sender[1]), arrived)
