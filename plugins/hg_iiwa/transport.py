"""The FRI client's UDP socket: one local port, one controller address. Bytes only.

Like the controller's own client, the socket accepts datagrams only from the configured
controller address *and* port; unlike a ``connect()``-ed socket it sees the others, so they are
counted (:attr:`UdpTransport.foreign`) and the last sender is remembered for the error message
that explains a wrong address. Answers go to the controller address.
"""

from __future__ import annotations

import errno
import logging
import select
import socket
import struct
import sys
import time
from typing import NamedTuple

from hgcli.api import DriverError

log = logging.getLogger(__name__)

__all__ = ["Datagram", "UdpTransport", "bind_udp", "enable_timestamps", "receive_stamped"]

_BUFFER = 65536  # larger than any datagram: an oversized one arrives whole and is counted
#: SO_TIMESTAMPNS (Linux: 35; Python does not export it): the kernel stamps each datagram's
#: arrival (CLOCK_REALTIME, ns), so latencies include the time until the process woke up.
_SO_TIMESTAMPNS = getattr(socket, "SO_TIMESTAMPNS", 35 if sys.platform.startswith("linux")
                          else None)
_TIMESPEC = struct.Struct("@qq")
_ANCILLARY = socket.CMSG_SPACE(_TIMESPEC.size) if hasattr(socket, "CMSG_SPACE") else 0
_select = select.select
#: the busy poll's window reaches at most this fraction of the send period either side of the
#: expected arrival: the thread sleeps for a fifth of each period at least (a SCHED_FIFO
#: thread that never sleeps is throttled by the kernel, and starves its core)
MAX_SPIN_FRACTION = 0.4


class Datagram(NamedTuple):
    """One received datagram.

    Attributes:
        data: its bytes.
        arrived_ns: when the kernel received it (``time.time_ns`` clock; without kernel time
            stamps, when the receive call returned).
        returned_ns: when the receive call returned (``time.time_ns`` clock).
    """

    data: bytes
    arrived_ns: int
    returned_ns: int


def enable_timestamps(sock: socket.socket) -> bool:
    """Ask the kernel to stamp arrivals (:func:`receive_stamped` reads them); False if not."""
    if _SO_TIMESTAMPNS is None or not _ANCILLARY:
        return False
    try:
        sock.setsockopt(socket.SOL_SOCKET, _SO_TIMESTAMPNS, 1)
    except OSError:
        return False
    return True


class BindError(OSError):
    """A UDP port could not be bound; ``why`` says why in one phrase."""

    def __init__(self, local: tuple[str, int], why: str) -> None:
        super().__init__(f"cannot bind UDP {local[0]}:{local[1]}: {why}")
        self.why = why


def bind_udp(local: tuple[str, int]) -> tuple[socket.socket, tuple[str, int], bool]:
    """A UDP socket bound to ``local``: (the socket, the bound (host, port), whether the
    kernel stamps each datagram's arrival (:func:`enable_timestamps`)).

    Raises:
        BindError: the port is in use, or the address is not one of this computer's.
    """
    sock = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
    try:
        sock.bind(local)
    except OSError as err:
        sock.close()
        if err.errno == errno.EADDRINUSE:
            why = "port in use (another FRI client or simulator?)"
        elif err.errno == errno.EADDRNOTAVAIL:
            why = "not an address of this computer"
        else:
            why = err.strerror or str(err)
        raise BindError(local, why) from err
    host, port = sock.getsockname()[:2]
    return sock, (host, port), enable_timestamps(sock)


def receive_stamped(sock: socket.socket, buf: bytearray, stamped: bool
                    ) -> tuple[int, tuple[str, int], int, int]:
    """``recvfrom_into`` with the arrival time: (size, sender, arrived_ns, returned_ns)."""
    if not stamped:
        n, sender = sock.recvfrom_into(buf)
        now = time.time_ns()
        return n, sender, now, now
    n, ancillary, _, sender = sock.recvmsg_into([buf], _ANCILLARY)
    now = time.time_ns()
    arrived = now
    for level, kind, data in ancillary:
        if level == socket.SOL_SOCKET and kind == _SO_TIMESTAMPNS and len(data) >= _TIMESPEC.size:
            sec, nsec = _TIMESPEC.unpack_from(data)
            arrived = min(sec * 1_000_000_000 + nsec, now)
    return n, sender, arrived, now


class UdpTransport:
    """A bound UDP socket exchanging datagrams with one peer.

    Args:
        local_host: address to bind ("0.0.0.0": every interface).
        local_port: port to bind (FRI: 30200; 0 picks a free one).
        peer_host: the controller's IPv4 address.
        peer_port: the controller's port.

    Attributes:
        received: datagrams accepted from the peer.
        sent: datagrams sent.
        foreign: datagrams from any other address or port, dropped.
        last_foreign: (host, port) of the last dropped sender, or None.
        busy_poll_s: [s] 0: a receive waits in the kernel. Else, around the next datagram's
            expected arrival (the last one's + :attr:`period_s`), from ``busy_poll_s`` before
            it to ``busy_poll_s`` after it (at most :data:`MAX_SPIN_FRACTION` of the period
            either side), a receive asks the socket again and again without sleeping; before
            and after that window it waits in the kernel.
        period_s: [s] the peer's send period, for ``busy_poll_s`` (0: unknown, no spinning).
    """

    def __init__(self, local_host: str, local_port: int, peer_host: str, peer_port: int) -> None:
        self.local = (local_host, local_port)
        self.peer = (peer_host, peer_port)
        self.received = 0
        self.sent = 0
        self.foreign = 0
        self.last_foreign: tuple[str, int] | None = None
        self._sock: socket.socket | None = None
        self._address: tuple[str, int] = ("", 0)  # as bound by open()
        self._stamped = False
        self._buf = bytearray(_BUFFER)
        self._view = memoryview(self._buf)
        self.busy_poll_s = 0.0
        self.period_s = 0.0
        self._last_s = 0.0  # perf_counter when the last datagram from the peer was taken

    # -- life cycle -------------------------------------------------------------------------
    def open(self) -> tuple[str, int]:
        """Bind the socket; returns the bound (host, port).

        Raises:
            DriverError: the port is in use or the address is not local.
        """
        if self._sock is not None:
            return self.address
        try:
            sock, self._address, self._stamped = bind_udp(self.local)
        except BindError as err:
            host, port = self.local
            raise DriverError(f"cannot bind UDP {host}:{port} for FRI: {err.why}") from err
        self._sock = sock
        return self.address

    def close(self) -> None:
        sock, self._sock = self._sock, None  # no longer open before the descriptor goes
        if sock is not None:
            sock.close()

    @property
    def address(self) -> tuple[str, int]:
        """The bound local (host, port), as bound at :meth:`open` (no system call: a thread
        that asks while another closes the socket gets the address or "not open", never
        EBADF)."""
        if self._sock is None:
            raise DriverError("FRI socket is not open")
        return self._address

    # -- datagrams --------------------------------------------------------------------------
    def receive(self, timeout_s: float) -> Datagram | None:
        """The next datagram from the peer.

        Datagrams from other senders are counted and skipped. Returns None when nothing from
        the peer arrives within ``timeout_s`` [s] (0: only what is already queued). With
        :attr:`busy_poll_s`, the wait spins around the expected arrival (see the class).
        """
        sock = self._sock
        if sock is None:
            raise DriverError("FRI socket is not open")
        now = time.perf_counter()
        deadline = now + timeout_s
        spin_from = spin_until = 0.0  # no window: wait in the kernel until the deadline
        if timeout_s > 0.0 and self.busy_poll_s > 0.0 and self.period_s > 0.0 and self._last_s:
            expected = self._last_s + self.period_s
            half = min(self.busy_poll_s, MAX_SPIN_FRACTION * self.period_s)
            spin_from = min(expected - half, deadline)
            spin_until = min(expected + half, deadline)
        while True:
            # in the kernel until the window opens (select: a socket's timeout is in whole
            # milliseconds), spinning inside it, in the kernel after it
            if now < spin_from:
                try:
                    _select((sock,), (), (), spin_from - now)
                except (OSError, ValueError) as err:  # closed by another thread meanwhile
                    raise DriverError(f"FRI socket receive failed: {err}") from err
                wait = 0.0
            elif now < spin_until:
                wait = 0.0
            else:
                wait = deadline - now
            try:
                if wait <= 0.0:
                    if sock.gettimeout() != 0.0:  # a spin repeats this: one system call less
                        sock.setblocking(False)
                else:
                    sock.settimeout(wait)
                n, sender, arrived, returned = receive_stamped(sock, self._buf, self._stamped)
            except (BlockingIOError, TimeoutError):
                now = time.perf_counter()
                if now < deadline:
                    continue
                return None
            except OSError as err:
                raise DriverError(f"FRI socket receive failed: {err.strerror or err}") from err
            if sender[0] == self.peer[0] and sender[1] == self.peer[1]:
                self.received += 1
                self._last_s = time.perf_counter()
                return Datagram(bytes(self._view[:n]), arrived, returned)
            now = time.perf_counter()
            self.foreign += 1
            self.last_foreign = (sender[0], sender[1])

    def send(self, datagram: bytes) -> int:
        """Send one datagram to the peer.

        Returns:
            the time it was handed to the socket (``time.time_ns`` clock), taken just before
            the system call: on loopback the call may return only after the woken receiver
            has run, which is not this side's latency.
        """
        sock = self._sock
        if sock is None:
            raise DriverError("FRI socket is not open")
        handed = time.time_ns()
        try:
            sock.sendto(datagram, self.peer)
        except OSError as err:
            raise DriverError(f"cannot send to the FRI controller {self.peer[0]}:"
                              f"{self.peer[1]}: {err.strerror or err}") from err
        self.sent += 1
        return handed
