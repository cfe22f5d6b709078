"""The logging process of :class:`hgcli.viz.sink.RerunSink`: it opens the stream itself and
logs the blocks of rows it receives, so the control loop's process never waits for rerun (no
shared GIL).

Messages: the worker says ``{"ready": True}`` on its pipe once the stream is open and the
model logged; the parent puts N x C row blocks on the queue and ``None`` at the end; the worker
answers ``{"rows", "error", "warnings"}`` after the stream is closed. If
the parent dies, the worker closes the stream with what it has (the ``.rrd`` stays readable).
"""

from __future__ import annotations

import os
import queue
from pathlib import Path
from typing import Any

PARENT_CHECK_S = 0.5


def run(blocks: Any, result: Any, plan: Any, tool_data: dict[str, Any], model_path: Path | None,
        link_rate_hz: float, name: str | None) -> None:
    """Entry point of the logging process (``multiprocessing`` target)."""
    from hgcli.config import ToolConfig
    from hgcli.viz.blueprint import guide_blueprint
    from hgcli.viz.columns import RowLogger
    from hgcli.viz.stream import open_plan

    parent = os.getppid()
    known = len(plan.warnings)
    error: str | None = None
    rows = 0
    stream = None
    try:
        stream = open_plan(plan, name, guide_blueprint())
        logger = RowLogger(stream.rec, ToolConfig.model_validate(tool_data), model_path,
                           link_rate_hz=link_rate_hz)
        logger.log_static()
        result.send({"ready": True})
        while True:
            try:
                block = blocks.get(timeout=PARENT_CHECK_S)
            except queue.Empty:
                if os.getppid() != parent:
                    error = "the logging process lost its parent; stream closed early"
                    break
                continue
            if block is None:
                break
            if error is None:
                try:
                    logger.log(block)
                except Exception as err:  # keep draining; report once
                    error = f"rerun logging stopped: {type(err).__name__}: {err}"
        rows = logger.rows_logged
    except Exception as err:
        error = error or f"rerun logging process failed: {type(err).__name__}: {err}"
    finally:
        if stream is not None:
            stream.close()
        warnings = list(plan.warnings[known:])
        try:
            result.send({"rows": rows, "error": error, "warnings": warnings})
        except (OSError, EOFError):
            pass
