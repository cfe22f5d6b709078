"""Ctrl-C and SIGTERM in the `hg` process: one behaviour from the first line of start-up on.

Both end the command as Ctrl-C does (:class:`KeyboardInterrupt`): a run holds the robot and
flushes what it recorded (:func:`hgcli.loop.run`), anything else stops, and ``hg`` exits with
130 and one line. One exception: a signal that arrives while a module is being imported (the
plugins and the numerical libraries take a second or two to import) is held until the import
is done, at the next :func:`checkpoint`. Raised inside an import, the interrupt surfaces as
whatever the importing library makes of it (a traceback, or an ``ImportError: initialization
failed`` blamed on the plugin). The checkpoints are after every plugin is loaded
(:func:`hgcli.registry.load`), at the start of every control loop (before its first command)
and at the end of ``hg``'s ``main``.

Once a run's control loop has ended, signals are held too (:func:`hold` until
:func:`release`): the robot's hold, the end of the sessions the way the controller and the
sensor expect, the last flush of the recording and the summary are not cut short; the
interrupt is taken after them.

Only the command line installs the handler (:func:`install`, from the main thread); importing
hgcli as a library changes no signal handling.
"""

from __future__ import annotations

import signal
import threading
from types import FrameType

__all__ = ["checkpoint", "hold", "install", "installed", "last_reason", "reason", "release"]

_pending: list[int] = []
_installed = False
_holding = False
_last: int | None = None


def reason(signum: int) -> str:
    """What the interrupt is called in messages and summaries."""
    return "terminated (SIGTERM)" if signum == signal.SIGTERM else "interrupted (Ctrl-C)"


def _in_import(frame: FrameType | None) -> bool:
    while frame is not None:
        if frame.f_code.co_filename.startswith("<frozen importlib"):
            return True
        frame = frame.f_back
    return False


def _handler(signum: int, frame: FrameType | None) -> None:
    global _last
    _last = signum
    if _holding or _in_import(frame):
        if not _pending:
            _pending.append(signum)
        return
    _pending.clear()
    raise KeyboardInterrupt(reason(signum))


def install() -> None:
    """Take Ctrl-C and SIGTERM as described above (main thread only; elsewhere a no-op)."""
    global _installed
    if threading.current_thread() is not threading.main_thread():
        return
    for sig in (signal.SIGINT, signal.SIGTERM):
        signal.signal(sig, _handler)
    _installed = True


def installed() -> bool:
    """Whether :func:`install` took the signals in this process."""
    return _installed


def last_reason() -> str | None:
    """The :func:`reason` of the last signal taken, or None."""
    return None if _last is None else reason(_last)


def hold() -> None:
    """Hold signals from now on (when installed): they are raised at :func:`release`."""
    global _holding
    _holding = _installed


def release(deliver: bool = True) -> None:
    """Stop holding signals, and raise the one held meanwhile (:func:`checkpoint`); with
    ``deliver`` false it is dropped (an error is already on its way out).

    Raises:
        KeyboardInterrupt: a signal arrived while held.
    """
    global _holding
    _holding = False
    if deliver:
        checkpoint()
    else:
        _pending.clear()


def checkpoint() -> None:
    """Raise the interrupt that arrived during an import, if one did.

    Raises:
        KeyboardInterrupt: with the signal's :func:`reason`.
    """
    if _pending:
        signum = _pending[0]
        _pending.clear()
        raise KeyboardInterrupt(reason(signum))
