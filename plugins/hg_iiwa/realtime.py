"""Real-time scheduling of the calling thread, and the garbage collector at idle moments.

:func:`realtime_priority`: SCHED_FIFO while a block runs, then as before. Only the calling
thread's policy changes (threads it starts inherit it on Linux). Linux only; raising the
priority needs CAP_SYS_NICE or an rtprio limit (docs/fri.md).

:func:`idle_collection`: Python's cyclic garbage collector runs when allocations cross its
threshold, wherever the program is: in the middle of a control tick, between a monitoring
message's arrival and its answer. Measured on the 1 ms FRI loop (docs/performance.md), a
young-generation collection takes some 50-100 us, a middle-generation one about 1 ms, every few
hundred ticks, and a full one tens of milliseconds: late answers. Inside the block,
:func:`collect_if_due` (called by the receiver just before it waits for the next datagram,
when the client has nothing to do) collects the young or middle generation ahead of the
automatic collector, so that it does not fire during a tick, and full collections are put off
for the session. Outside the block :func:`collect_if_due` does nothing.
"""

from __future__ import annotations

import gc
import logging
import os
import threading
from collections.abc import Iterator
from contextlib import contextmanager, nullcontext

from hgcli.api import DriverError

log = logging.getLogger(__name__)

__all__ = ["collect_if_due", "idle_collection", "realtime_priority"]


@contextmanager
def realtime_priority(priority: int | None, idle_gc: bool = True) -> Iterator[None]:
    """Run the calling thread SCHED_FIFO at ``priority`` (1-99) inside the block, and (unless
    ``idle_gc`` is False) the garbage collector only at idle moments (:func:`idle_collection`).

    None leaves the scheduling alone. The previous policy and parameters are restored on exit.

    Raises:
        DriverError: SCHED_FIFO is not available, or raising the priority is not permitted;
            the message names the option (``realtime_priority``) and the remedy.
    """
    with idle_collection() if idle_gc else nullcontext():
        with _scheduling(priority):
            yield


@contextmanager
def _scheduling(priority: int | None) -> Iterator[None]:
    if priority is None:
        yield
        return
    try:
        old = (os.sched_getscheduler(0), os.sched_getparam(0))
        os.sched_setscheduler(0, os.SCHED_FIFO, os.sched_param(priority))
    except AttributeError as err:
        raise DriverError("realtime_priority: SCHED_FIFO is not available on this "
                          "system") from err
    except OSError as err:
        raise DriverError(f"realtime_priority {priority}: not permitted ({err.strerror}); "
                          "grant an rtprio limit (docs/fri.md) or remove the option") from err
    try:
        yield
    finally:
        try:
            os.sched_setscheduler(0, old[0], old[1])
        except OSError:  # pragma: no cover - dropping priority is always allowed
            log.warning("could not restore the scheduling policy")


_idle_lock = threading.Lock()
_idle_depth = 0  # nested idle_collection blocks (one per open driver)
_idle_active = False
_idle_thread = 0  # the thread that entered the outer block: the control loop's

#: Inside the block the oldest generation's threshold is this many times Python's: a full
#: collection (every object made since the start: tens to hundreds of milliseconds) becomes
#: rare enough not to fall inside a session of minutes.
OLDEST_THRESHOLD_FACTOR = 100


@contextmanager
def idle_collection() -> Iterator[None]:
    """Inside the block, garbage is collected ahead of Python's own schedule, at the moments
    :func:`collect_if_due` is called (module doc).

    Everything alive is frozen on entry (no collection: ``hgcli.loop.run`` collects before its
    first tick); the automatic collector stays on, for phases that allocate much between two
    idle moments (start-up), with the oldest generation's threshold raised
    (:data:`OLDEST_THRESHOLD_FACTOR`). Thresholds and frozen objects are restored when the
    last block ends; blocks nest (two drivers open in one process)."""
    global _idle_depth, _idle_active, _idle_thread
    with _idle_lock:
        _idle_depth += 1
        outer = _idle_depth == 1
        if outer:
            thresholds = gc.get_threshold()
            gc.freeze()
            gc.set_threshold(thresholds[0], thresholds[1],
                             thresholds[2] * OLDEST_THRESHOLD_FACTOR)
            _idle_active = True
            _idle_thread = threading.get_ident()
    try:
        yield
    finally:
        with _idle_lock:
            _idle_depth -= 1
            if outer:
                _idle_active = False
                gc.set_threshold(*thresholds)
                gc.unfreeze()


def collect_if_due() -> int | None:
    """Inside :func:`idle_collection`: when the young generation is past half its threshold,
    collect it now, or the middle one if the automatic collector's next collection would be
    of that one; returns the generation collected, or None (nothing due, or outside the
    block). At some 15 tracked objects a tick, the automatic collector then never fires in
    the middle of a tick.

    Only the thread that entered the block collects: the keep-alive thread, which answers
    while the loop's thread is busy elsewhere (start-up, a hold), leaves the collections to
    the automatic collector, as without the block."""
    if not _idle_active or threading.get_ident() != _idle_thread:
        return None
    counts = gc.get_count()
    thresholds = gc.get_threshold()
    if counts[0] < thresholds[0] // 2:
        return None
    generation = 1 if counts[1] >= thresholds[1] else 0
    gc.collect(generation)
    return generation
