"""The FRI client's UDP socket: one local port, one controller address. Bytes only.

Like the controller's own client, the socket accepts datagrams only from the configured
controller address *and* port; unlike a ``connect()``-ed socket it sees the others, so they are
counted (:attr:`UdpTransport.foreign`) and the last sender is remembered for the error message
that explains a wrong address. Answers go to the controller address.
"""

from __future__ import annotations

import errno
import logging
import socket
import time

from hgcli.errors import DriverError

log = logging.getLogger(__name__)

__all__ = ["UdpTransport"]

_BUFFER = 65536  # larger than any datagram: an oversized one arrives whole and is counted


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
    """

    def __init__(self, local_host: str, local_port: int, peer_host: str, peer_port: int) -> None:
        self.local = (local_host, local_port)
        self.peer = (peer_host, peer_port)
        self.received = 0
        self.sent = 0
        self.foreign = 0
        self.last_foreign: tuple[str, int] | None = None
        self._sock: socket.socket | None = None
        self._buf = bytearray(_BUFFER)
        self._view = memoryview(self._buf)

    # -- life cycle -------------------------------------------------------------------------
    def open(self) -> tuple[str, int]:
        """Bind the socket; returns the bound (host, port).

        Raises:
            DriverError: the port is in use or the address is not local.
        """
        if self._sock is not None:
            return self.address
        sock = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
        try:
            sock.bind(self.local)
        except OSError as err:
            sock.close()
            host, port = self.local
            if err.errno == errno.EADDRINUSE:
                why = "port in use (another FRI client or simulator?)"
            elif err.errno == errno.EADDRNOTAVAIL:
                why = "not an address of this computer"
            else:
                why = err.strerror or str(err)
            raise DriverError(f"cannot bind UDP {host}:{port} for FRI: {why}") from err
        self._sock = sock
        return self.address

    def close(self) -> None:
        if self._sock is not None:
            self._sock.close()
            self._sock = None

    @property
    def address(self) -> tuple[str, int]:
        """The bound local (host, port)."""
        if self._sock is None:
            raise DriverError("FRI socket is not open")
        host, port = self._sock.getsockname()[:2]
        return host, port

    # -- datagrams --------------------------------------------------------------------------
    def receive(self, timeout_s: float) -> tuple[bytes, float] | None:
        """The next datagram from the peer and its arrival time (``time.perf_counter`` [s]).

        Datagrams from other senders are counted and skipped. Returns None when nothing from
        the peer arrives within ``timeout_s`` [s] (0: only what is already queued).
        """
        sock = self._sock
        if sock is None:
            raise DriverError("FRI socket is not open")
        deadline = time.perf_counter() + timeout_s
        while True:
            remaining = deadline - time.perf_counter()
            try:
                if remaining <= 0.0:
                    sock.setblocking(False)
                else:
                    sock.settimeout(remaining)
                n, sender = sock.recvfrom_into(self._buf)
            except (BlockingIOError, TimeoutError):
                return None
            except OSError as err:
                raise DriverError(f"FRI socket receive failed: {err.strerror or err}") from err
            arrived = time.perf_counter()
            if sender[0] == self.peer[0] and sender[1] == self.peer[1]:
                self.received += 1
                return bytes(self._view[:n]), arrived
            self.foreign += 1
            self.last_foreign = (sender[0], sender[1])

    def send(self, datagram: bytes) -> float:
        """Send one datagram to the peer.

        Returns:
            the time it was handed to the socket (``time.perf_counter`` [s]), taken just
            before the system call: on loopback the call may return only after the woken
            receiver has run, which is not this side's latency.
        """
        sock = self._sock
        if sock is None:
            raise DriverError("FRI socket is not open")
        handed = time.perf_counter()
        try:
            sock.sendto(datagram, self.peer)
        except OSError as err:
            raise DriverError(f"cannot send to the FRI controller {self.peer[0]}:"
                              f"{self.peer[1]}: {err.strerror or err}") from err
        self.sent += 1
        return handed
