"""The FRI client's receiving side: poll the socket, decode, drop what is malformed, drain.

Each datagram from the controller is decoded with the configured framing (or, with
``fri_version = "auto"``, the framing sniffed from the first one that decodes, then kept).
Malformed datagrams (random bytes, truncated, oversized, other message types, wrong joint array
length, NaN) and commanding-state messages lacking a field the controller always sends are
dropped and counted by kind; messages whose sequence counter the session rejects (stale,
replayed or out of window, :func:`hg_iiwa.session.classify`) are skipped. Every other
message goes through the :class:`~hg_iiwa.session.ClientSession` and is handed to an observer,
which may raise to stop the client. :meth:`Receiver.drain` lets the newest queued message that
wants a command supersede older ones (which are still handed back, to be answered).
"""

from __future__ import annotations

import time
from collections import Counter
from collections.abc import Callable
from typing import NamedTuple, Protocol

from .codec import Framing, FriDecodeError, decode_monitoring, sniff_framing
from .messages import Monitoring
from .realtime import collect_if_due
from .session import ClientSession, Reaction
from .transport import Datagram

__all__ = ["Received", "Receiver", "Transport"]

_MAX_TRANSITIONS = 64  # kept for the run summary
_MAX_OWED = 64  # unanswered messages kept: older ones are past answering


class Transport(Protocol):
    """What the receiver needs of :class:`~hg_iiwa.transport.UdpTransport`."""

    peer: tuple[str, int]
    foreign: int
    last_foreign: tuple[str, int] | None

    @property
    def address(self) -> tuple[str, int]: ...

    def receive(self, timeout_s: float) -> Datagram | None: ...


class Received(NamedTuple):
    """One accepted monitoring message and the datagram it came in."""

    reaction: Reaction
    datagram: Datagram


def missing_field(msg: Monitoring) -> str | None:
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


class Receiver:
    """Monitoring messages from the controller, decoded and observed.

    Args:
        transport: the socket.
        session: the client session every accepted message goes through.
        framing: the framing to decode with, or None to detect it from the first datagram.
        observe: called with each accepted reaction (counter not rejected); may raise to stop.

    Attributes:
        framing: the framing in use (None until detected).
        dropped: datagrams dropped, by kind (the codec's kinds and ``incomplete``).
        superseded: messages that wanted a command but a newer one was already queued.
        owed: the accepted messages due an answer that have not been answered yet, oldest
            first (the caller removes each one it answers, :meth:`settle`), so that none is
            lost when the caller is interrupted between receiving and answering.
        transitions: the session's state changes, ``"OLD->NEW"`` (the first 64).
        last_message: the newest accepted message, or None.
    """

    def __init__(self, transport: Transport, session: ClientSession, framing: Framing | None,
                 observe: Callable[[Reaction], None]) -> None:
        self.transport = transport
        self.session = session
        self.framing = framing
        self.dropped: Counter[str] = Counter()
        self.superseded = 0
        self.owed: list[Received] = []
        self.transitions: list[str] = []
        self.last_message: Monitoring | None = None
        self._last_decode_error = ""
        self._observe = observe

    def decode(self, datagram: bytes) -> Monitoring | None:
        """The message in ``datagram``, or None (dropped and counted)."""
        framing = self.framing or sniff_framing(datagram)
        try:
            msg = decode_monitoring(datagram, framing)
        except FriDecodeError as err:
            self.dropped[err.kind] += 1
            self._last_decode_error = str(err)
            return None
        missing = missing_field(msg)
        if missing is not None:
            self.dropped["incomplete"] += 1
            self._last_decode_error = f"incomplete FRI datagram: {missing}"
            return None
        if self.framing is None:
            self.framing = framing
        return msg

    def poll(self, timeout_s: float) -> Received | None:
        """The next valid message with an accepted counter within ``timeout_s`` [s], observed;
        or None.

        Before it waits (``timeout_s`` > 0) it lets the garbage collector run if a collection
        is due (:func:`hg_iiwa.realtime.collect_if_due`): the client has answered and has
        nothing to do until the next datagram arrives.
        """
        if timeout_s > 0.0:
            collect_if_due()
        deadline = time.perf_counter() + timeout_s
        receive = self.transport.receive
        while True:
            # a poll without waiting (drain) asks for 0.0 without reading the clock again
            got = receive(0.0 if timeout_s <= 0.0 else max(0.0, deadline - time.perf_counter()))
            if got is None:
                return None
            msg = self.decode(got.data)
            if msg is None:
                continue
            reaction = self.session.receive(msg)
            if reaction.stale:
                continue
            self.last_message = msg
            if reaction.changed and len(self.transitions) < _MAX_TRANSITIONS:
                self.transitions.append(f"{reaction.previous.name}->{reaction.state.name}")
            received = Received(reaction, got)
            if reaction.due:
                self.owed.append(received)
                del self.owed[:-_MAX_OWED]
            self._observe(reaction)
            return received

    def settle(self, got: Received) -> None:
        """``got`` has been answered: it is no longer owed."""
        for i, owed in enumerate(self.owed):
            if owed is got:
                del self.owed[i]
                return

    def drain(self, got: Received) -> tuple[Received, list[Received]]:
        """The newest queued message that wants a command, and the messages before it.

        Args:
            got: a message that wants a command.

        Returns ``(newest, older)``: ``newest`` supersedes ``got`` and every other queued
        message that wants a command (counted in :attr:`superseded`); ``older`` holds the
        others (``got`` included, unless it is the newest), in order, for the caller to
        answer too, so that none goes unanswered.
        """
        newer = self.poll(0.0)
        if newer is None and got.reaction.wants_command:  # the common case: nothing queued
            return got, []
        batch = [got]
        while newer is not None:
            batch.append(newer)
            newer = self.poll(0.0)
        i = max(k for k, r in enumerate(batch) if r.reaction.wants_command)
        self.superseded += sum(r.reaction.wants_command for r in batch) - 1
        return batch[i], batch[:i] + batch[i + 1:]

    def silence(self, timeout_s: float) -> str:
        """Why nothing arrived for ``timeout_s`` [s], in one line: what was ignored instead."""
        host, port = self.transport.peer
        text = f"no FRI datagram from {host}:{port} for {timeout_s:g} s"
        if self.session.received == 0:
            local = self.transport.address[1]
            text += (f" (is the Sunrise application running and sending to this computer's "
                     f"port {local}?)")
        else:
            text += f" (controller was in {self.session.state.name})"
        if self.transport.foreign:
            fh, fp = self.transport.last_foreign or ("?", 0)
            text += (f"; ignored {self.transport.foreign} datagram(s) from other senders, last "
                     f"{fh}:{fp}: check controller_host and controller_port")
        s = self.session
        rejected = s.stale + s.replayed + s.out_of_window
        if rejected:
            text += (f"; rejected {rejected} datagram(s) for their sequence counter (stale "
                     f"{s.stale}, replayed {s.replayed}, out of window {s.out_of_window})")
        bad = sum(self.dropped.values())
        if bad:
            text += (f"; {bad} datagram(s) could not be decoded, last: "
                     f"{self._last_decode_error} (check fri_version)")
        return text
