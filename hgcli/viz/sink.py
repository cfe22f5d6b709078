"""The control loop's rerun sink: live view of a run without disturbing a 1 kHz loop.

``write(tick)`` runs on the loop's thread and only copies the tick's recording row into a
preallocated block (:func:`hgcli.sinks.tick_row`, some 10 µs). Every ``batch_ticks`` ticks the
block goes to a logging thread, which sends it in columns (:class:`hgcli.viz.columns.RowLogger`:
one ``send_columns`` per entity and block, the bodies' poses decimated). The viewer is
``batch_ticks`` ticks behind the robot (0.1 s at 1 kHz by default).
"""

from __future__ import annotations

import logging
import queue
import threading
from pathlib import Path
from typing import Any

import numpy as np

from hgcli.config import ToolConfig
from hgcli.loop import Tick
from hgcli.recording import COLUMNS
from hgcli.robot_model import JointLimits
from hgcli.sinks import tick_row
from hgcli.viz.columns import RowLogger
from hgcli.viz.stream import VizStream

log = logging.getLogger(__name__)

JOIN_TIMEOUT_S = 60.0


class RerunSink:
    """Streams every tick of a run to rerun, from a background thread.

    Args:
        stream: the open stream (:func:`hgcli.viz.stream.open_stream`); closed with the sink.
        tool: the tool config of the run.
        model_path: the robot's MJCF; None: the shipped iiwa 7.
        limits: joint limits for the range plot; None: from the model.
        batch_ticks: ticks per block sent to rerun.
        link_rate_hz: rate of the robot bodies' poses in the 3D view [Hz].
        threaded: log from a background thread (False: on the caller's thread, at each block).
    """

    def __init__(self, stream: VizStream, tool: ToolConfig, model_path: Path | None = None,
                 limits: JointLimits | None = None, batch_ticks: int = 100,
                 link_rate_hz: float = 50.0, threaded: bool = True) -> None:
        if batch_ticks < 1:
            raise ValueError(f"batch_ticks must be >= 1, got {batch_ticks}")
        self.stream = stream
        self.logger = RowLogger(stream.rec, tool, model_path, limits, link_rate_hz)
        self.logger.log_static()
        self.batch_ticks = batch_ticks
        self._buf = np.empty((batch_ticks, len(COLUMNS)))
        self._n = 0
        self.error: str | None = None
        self._closed = False
        self._queue: queue.SimpleQueue[np.ndarray | None] | None = None
        self._thread: threading.Thread | None = None
        if threaded:
            self._queue = queue.SimpleQueue()
            self._thread = threading.Thread(target=self._work, name="hgcli-rerun", daemon=True)
            self._thread.start()

    def write(self, tick: Tick) -> None:
        """Copy the tick's row; hand a full block to the logging thread."""
        self._buf[self._n] = tick_row(tick)
        self._n += 1
        if self._n == self.batch_ticks:
            self._submit(self._buf)
            self._buf = np.empty_like(self._buf)
            self._n = 0

    def _submit(self, block: np.ndarray) -> None:
        if self._queue is not None:
            self._queue.put(block)
        else:
            self._log(block)

    def _log(self, block: np.ndarray) -> None:
        if self.error is not None:
            return
        try:
            self.logger.log(block)
        except Exception as err:  # a viewer problem must never stop the run
            self.error = f"rerun logging stopped: {type(err).__name__}: {err}"
            self.stream.warnings.append(self.error)
            log.warning(self.error)

    def _work(self) -> None:
        assert self._queue is not None
        while True:
            block = self._queue.get()
            if block is None:
                return
            self._log(block)

    def close(self) -> None:
        """Send the last rows, stop the thread, flush and close the stream. Idempotent."""
        if self._closed:
            return
        self._closed = True
        if self._n:
            self._submit(self._buf[: self._n].copy())
            self._n = 0
        if self._queue is not None and self._thread is not None:
            self._queue.put(None)
            self._thread.join(JOIN_TIMEOUT_S)
            if self._thread.is_alive():
                msg = f"rerun logging thread did not finish within {JOIN_TIMEOUT_S:g} s"
                self.stream.warnings.append(msg)
                log.warning(msg)
        self.stream.close()

    @property
    def rows_logged(self) -> int:
        return self.logger.rows_logged

    def summary(self) -> dict[str, Any]:
        out = self.stream.summary()
        out["rows"] = self.rows_logged
        return out
