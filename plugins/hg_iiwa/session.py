"""The FRI client's session: what to answer to each monitoring message. Pure: no socket, no clock.

The controller leads: each monitoring message carries the session state (IDLE,
MONITORING_WAIT, MONITORING_READY, COMMANDING_WAIT, COMMANDING_ACTIVE) and the client mirrors
it. :meth:`ClientSession.receive` takes one decoded message and returns a :class:`Reaction`;
:meth:`ClientSession.answer` builds the command for a reaction that is due an answer:

- IDLE: nothing is sent.
- MONITORING_WAIT / MONITORING_READY: the header (a 1.x controller's
  ``commandedJointPosition`` is echoed, as 1.x clients do).
- COMMANDING_WAIT: ``jointPosition`` = ``ipoData.jointPosition`` (the echo the controller
  synchronises on).
- COMMANDING_ACTIVE: ``jointPosition`` = the client's absolute joint targets [rad].

Receive multiplier N (``connectionInfo.receiveMultiplier``, 0 behaves as 1): the first message
and then every N-th is answered. Sequence counters: the command's ``sequenceCounter`` is the
client's own, from 0, +1 per command; its ``reflectedSequenceCounter`` is the answered
message's ``sequenceCounter``.

The controller's counter goes up by one per message, so a message is taken only if its counter
is 1 ... :data:`WINDOW` ahead of the last one taken (uint32 arithmetic). Every other message
is rejected, counted and never answered: a duplicate or a message reordered by the network
(at most :data:`WINDOW` behind: ``stale``), an older one (further behind: ``replayed``, a
datagram recorded earlier and sent again) or one too far ahead (``out_of_window``: more lost
messages than any live connection survives). A controller that really restarts its counter
(a new session) is followed only outside an overlay: after :data:`RESYNC_RUN` consecutive
counters from the new origin, all in a monitoring state (``resynchronised``). A single forged
or replayed datagram is therefore never taken as the current state.

Only the POSITION client command mode with a joint overlay in POSITION_CONTROLMODE is commanded.
In any other mode the session *refuses*: it answers with the header only (never a joint
position) and :attr:`Reaction.refusal` says why, in one line.
"""

from __future__ import annotations

from dataclasses import dataclass

from .messages import (
    COMMAND_ID,
    Array,
    ClientCommandMode,
    Command,
    ControlMode,
    Monitoring,
    OverlayType,
    SessionState,
)

__all__ = ["RESYNC_RUN", "WINDOW", "ClientSession", "Reaction", "classify", "refusal_for"]

_U32 = 1 << 32
#: Messages at most this many counts ahead of the last one taken are taken (the gap is lost
#: messages); at most this many behind are ``stale`` (network reordering, duplicates); further
#: behind ``replayed``, further ahead ``out_of_window``.
WINDOW = 1024
#: Kept for callers of the former name: the largest distance behind that counts as stale.
STALE_WINDOW = WINDOW
#: Consecutive counters from a new origin, all outside an overlay, that make the client follow
#: a controller that restarted its counter.
RESYNC_RUN = 8


def classify(seq: int, last: int | None) -> str | None:
    """Why message ``seq`` is rejected after ``last`` (the last counter taken), or None.

    Returns ``"stale"`` (a duplicate, or at most :data:`WINDOW` behind), ``"replayed"``
    (further behind), ``"out_of_window"`` (more than :data:`WINDOW` ahead) or None (1 ...
    :data:`WINDOW` ahead, or no message taken yet).
    """
    if last is None:
        return None
    ahead = (seq - last) % _U32
    if 0 < ahead <= WINDOW:
        return None
    if ahead == 0 or _U32 - ahead <= WINDOW:
        return "stale"
    return "replayed" if ahead > _U32 // 2 else "out_of_window"


def refusal_for(msg: Monitoring, command_period_s: float | None = None) -> str | None:
    """Why the client must not command during the overlay ``msg`` reports, or None.

    Accepted: ipoData present with a joint position, client command mode POSITION, a joint
    overlay (or none reported), robot control mode POSITION_CONTROLMODE, and, if
    ``command_period_s`` [s] is given and the controller reports its send period, a command
    period (send period x receive multiplier) equal to it within 1 %.
    """
    ipo = msg.ipo
    where = msg.session_state.name
    if ipo is None or ipo.q_ipo is None:
        return f"controller sent no ipoData.jointPosition in {where}; cannot synchronise"
    mode = ipo.client_command_mode
    if mode is not ClientCommandMode.POSITION:
        name = "none reported" if mode is None else mode.name
        return (f"controller runs the overlay in client command mode {name}; this client sends "
                "joint positions only: start the FRI overlay with ClientCommandMode.POSITION")
    if ipo.overlay_type is not None and ipo.overlay_type is not OverlayType.JOINT:
        return (f"controller runs a {ipo.overlay_type.name} overlay; this client needs a JOINT "
                "overlay (FRIJointOverlay)")
    if msg.control_mode is not ControlMode.POSITION_CONTROLMODE:
        name = "none reported" if msg.control_mode is None else msg.control_mode.name
        return (f"robot control mode is {name}; this client commands only in "
                "POSITION_CONTROLMODE (a positionHold with a PositionControlMode)")
    if command_period_s is not None and msg.send_period_ms:
        n = max(1, msg.receive_multiplier or 1)
        period_s = msg.send_period_ms * n * 1e-3
        if abs(period_s - command_period_s) > 0.01 * command_period_s:
            return (f"controller command period {period_s * 1e3:g} ms (send period "
                    f"{msg.send_period_ms} ms x receive multiplier {n}) differs from the control "
                    f"period {command_period_s * 1e3:g} ms: set the control rate to "
                    f"{1.0 / period_s:g} Hz (--rate) or change the Sunrise application")
    return None


@dataclass(frozen=True, eq=False)
class Reaction:
    """What one monitoring message means for the client.

    Attributes:
        message: the message.
        previous: the session state before it.
        state: the session state it reports.
        due: it is due an answer (receive multiplier; never for rejected or IDLE messages).
        stale: rejected for its sequence counter (see ``rejected``): ignored.
        refusal: why the client does not command this overlay (one line), or None.
        rejected: why its counter was rejected (``stale``, ``replayed``, ``out_of_window``),
            or None.
    """

    message: Monitoring
    previous: SessionState
    state: SessionState
    due: bool
    stale: bool = False
    refusal: str | None = None
    rejected: str | None = None

    @property
    def changed(self) -> bool:
        return self.state is not self.previous

    @property
    def wants_command(self) -> bool:
        """The controller applies the client's joint targets in the answer to this message."""
        return self.due and self.state is SessionState.COMMANDING_ACTIVE and self.refusal is None


def _reaction(message: Monitoring, previous: SessionState, state: SessionState, due: bool,
              stale: bool = False, refusal: str | None = None,
              rejected: str | None = None) -> Reaction:
    """``Reaction(message, previous, state, due, stale, refusal, rejected)``, built without the
    frozen dataclass's ``__init__`` (seven ``object.__setattr__`` calls, some 2 µs a message):
    the same fields in the instance's ``__dict__``, still read-only through the attributes."""
    reaction = _new(Reaction)
    reaction.__dict__.update(message=message, previous=previous, state=state, due=due,
                             stale=stale, refusal=refusal, rejected=rejected)
    return reaction


def _command(sequence: int, reflected_sequence: int, q: Array | None, has_command_data: bool,
             io: tuple[tuple[str, float], ...]) -> Command:
    """``Command(sequence, reflected_sequence, q=q, has_command_data=..., io=io)``, built as
    :func:`_reaction` is (eight fields: some 2.5 µs a command through ``__init__``)."""
    cmd = _new(Command)
    cmd.__dict__.update(sequence=sequence, reflected_sequence=reflected_sequence, q=q, tau=None,
                        wrench=None, has_command_data=has_command_data,
                        message_identifier=COMMAND_ID, io=io)
    return cmd


_new = object.__new__


class ClientSession:
    """The client side of one FRI connection (any number of overlays).

    Args:
        command_period_s: the client's control period [s]; an overlay whose command period
            differs is refused (None: not checked).

    Attributes:
        state: the session state of the last accepted message.
        sequence: the counter the next command will carry.
        received: messages accepted.
        answered: commands built.
        stale, replayed, out_of_window: messages rejected for their sequence counter
            (:func:`classify`).
        resynchronised: times the client followed a controller that restarted its counter.
        refusal: the current overlay's refusal, or None (cleared when the overlay ends).
    """

    def __init__(self, command_period_s: float | None = None) -> None:
        self.command_period_s = command_period_s
        self.state = SessionState.IDLE
        self.sequence = 0
        self.received = 0
        self.answered = 0
        self.stale = 0
        self.replayed = 0
        self.out_of_window = 0
        self.resynchronised = 0
        self.refusal: str | None = None
        self._last_sequence: int | None = None
        self._run: tuple[int, int] | None = None  # (last counter, length) of a new origin
        self._multiplier = 1
        self._count = 0

    @property
    def receive_multiplier(self) -> int:
        return self._multiplier

    def receive(self, msg: Monitoring) -> Reaction:
        """Take one decoded monitoring message; says whether and how to answer it."""
        previous = self.state
        last = self._last_sequence
        # classify()'s common case inline: 1 ... WINDOW ahead of the last counter taken
        if last is None or 0 < (msg.sequence - last) % _U32 <= WINDOW:
            rejected = None
        else:
            rejected = classify(msg.sequence, last)
        if rejected is not None and not self._resynchronise(msg, rejected):
            setattr(self, rejected, getattr(self, rejected) + 1)
            return _reaction(msg, previous, previous, False, True, self.refusal, rejected)
        self._run = None
        self._last_sequence = msg.sequence
        self.received += 1
        state = msg.session_state
        self.state = state
        if not state.commanding:
            self.refusal = None
        elif self.refusal is None:
            self.refusal = refusal_for(msg, self.command_period_s)
        multiplier = max(1, msg.receive_multiplier or 1)
        if multiplier != self._multiplier:
            self._multiplier = multiplier
            self._count = 0
        due = self._count % multiplier == 0
        self._count += 1
        if state is SessionState.IDLE:
            due = False
        return _reaction(msg, previous, state, due, False, self.refusal)

    def _resynchronise(self, msg: Monitoring, rejected: str) -> bool:
        """Whether a rejected message completes a run of :data:`RESYNC_RUN` consecutive
        counters from a new origin, outside an overlay (then the client follows it)."""
        if self.state.commanding or msg.session_state.commanding:
            self._run = None
            return False
        run = self._run
        if run is not None and (msg.sequence - run[0]) % _U32 == 1:
            self._run = (msg.sequence, run[1] + 1)
        else:
            self._run = (msg.sequence, 1)
        if self._run[1] < RESYNC_RUN:
            return False
        self.resynchronised += 1
        return True

    def answer(self, reaction: Reaction, q: Array | None = None,
               io: tuple[tuple[str, float], ...] = ()) -> Command:
        """The command answering ``reaction``'s message.

        Args:
            reaction: a due reaction from :meth:`receive`.
            q: joint position targets [rad]; required when ``reaction.wants_command``,
                ignored otherwise (COMMANDING_WAIT always echoes the ipo position).
            io: outputs to write, (name, value); sent only with joint targets in
                COMMANDING_ACTIVE (the controller takes output values only from a client
                that commands).

        Raises:
            ValueError: the reaction is not due, or joint targets are missing.
        """
        if not reaction.due:
            raise ValueError("this monitoring message is not due an answer")
        msg = reaction.message
        target: Array | None = None
        if reaction.refusal is not None and reaction.state.commanding:
            target = None
        elif reaction.state is SessionState.COMMANDING_ACTIVE:
            if q is None:
                raise ValueError("COMMANDING_ACTIVE needs joint position targets")
            target = q
        elif reaction.state is SessionState.COMMANDING_WAIT:
            assert msg.ipo is not None  # refusal_for() guarantees it
            target = msg.ipo.q_ipo
        else:
            target = msg.q_commanded  # 1.x echo in the monitoring states; None in 2.x
        outputs = io if reaction.wants_command else ()
        cmd = _command(self.sequence, msg.sequence, target, target is not None, outputs)
        self.sequence = (self.sequence + 1) % _U32
        self.answered += 1
        return cmd
