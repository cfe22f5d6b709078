"""Opening an explicit rerun ``RecordingStream`` where the options say, with the fallbacks.

Never the global recording: every logger in :mod:`hgcli.viz` receives the stream it writes to.
A viewer that cannot be reached (connect) or started (spawn) is not an error: the stream is
saved to the ``.rrd`` file instead and a warning is logged, so nothing of the run is lost.
"""

from __future__ import annotations

import logging
import os
import shutil
import socket
import subprocess
import sys
import time
import uuid
from dataclasses import dataclass, field
from pathlib import Path
from typing import TYPE_CHECKING, Any

from hgcli.errors import HgError
from hgcli.viz.options import Endpoint, RerunMode, RerunOptions

if TYPE_CHECKING:  # pragma: no cover - typing only; rerun is imported on use
    import rerun as rr

log = logging.getLogger(__name__)

APPLICATION_ID = "hgcli"
PROBE_TIMEOUT_S = 1.0
FLUSH_TIMEOUT_S = 10.0
SPAWN_TIMEOUT_S = 15.0
COMPACT_TIMEOUT_S = 120.0
#: Compact a saved ``.rrd`` when the stream closes (``rerun rrd optimize``).
COMPACT = True
#: The spawned viewer's memory limit: once it holds this much it drops the oldest data, so a
#: long live run cannot grow it without bound (measured: 363 MB to 852 MB over a 12-minute
#: run). ``HG_RERUN_MEMORY_LIMIT`` overrides it (a size, ``2GB``, or a share of RAM, ``25%``).
VIEWER_MEMORY_LIMIT = "1GB"


class VizError(HgError):
    """The rerun stream cannot be written at all (not even to a file)."""


@dataclass
class StreamPlan:
    """Where a stream goes, decided before it is opened (viewer started, address probed).

    Picklable, so a logging process can open the stream itself.

    Attributes:
        mode: the mode in effect (``auto`` resolved, ``save`` after a fallback).
        viewer_url: the viewer streamed to, or None.
        file: the ``.rrd`` written, or None.
        warnings: what went differently from the options (one line each).
    """

    mode: RerunMode
    viewer_url: str | None = None
    file: Path | None = None
    warnings: list[str] = field(default_factory=list)

    def describe(self) -> str:
        """Where the stream went, for a command's summary."""
        parts = []
        if self.viewer_url:
            parts.append(f"viewer {self.viewer_url}")
        if self.file:
            parts.append(f"file {self.file}")
        return ", ".join(parts) if parts else "nowhere"

    def summary(self) -> dict[str, Any]:
        """The ``rerun`` entry of a command's summary.json."""
        return {"to": self.describe(), "mode": self.mode.value, "viewer": self.viewer_url,
                "file": None if self.file is None else str(self.file),
                "warnings": list(self.warnings)}


@dataclass
class VizStream:
    """An open rerun stream and its plan.

    Attributes:
        rec: the explicit ``rerun.RecordingStream``.
        plan: where it goes.
    """

    rec: rr.RecordingStream
    plan: StreamPlan
    closed: bool = False

    @property
    def warnings(self) -> list[str]:
        return self.plan.warnings

    @property
    def file(self) -> Path | None:
        return self.plan.file

    @property
    def viewer_url(self) -> str | None:
        return self.plan.viewer_url

    def describe(self) -> str:
        return self.plan.describe()

    def summary(self) -> dict[str, Any]:
        return self.plan.summary()

    def close(self) -> None:
        """Flush everything and close the sinks (the file gets its footer). Idempotent."""
        if self.closed:
            return
        self.closed = True
        try:
            self.rec.flush(timeout_sec=FLUSH_TIMEOUT_S)
        except Exception as err:  # the SDK raises bare errors on a flush timeout
            msg = f"rerun: flush incomplete ({err})"
            self.warnings.append(msg)
            log.warning(msg)
        self.rec.disconnect()
        if COMPACT and self.plan.file is not None:
            problem = compact(self.plan.file)
            if problem is not None:
                msg = f"rerun: {self.plan.file} left as written, not compacted ({problem})"
                self.warnings.append(msg)
                log.warning(msg)


def compact(path: Path, timeout_s: float = COMPACT_TIMEOUT_S) -> str | None:
    """Rewrite the ``.rrd`` at ``path`` with its chunks compacted (``rerun rrd optimize``: the
    many small chunks a live stream sends become few large ones; a 2 s run: 535 chunks,
    2.2 MiB, became 51 and 1.4 MiB), replacing the file atomically; None when done, else why
    not (the file is then as written)."""
    exe = _viewer_executable()
    if exe is None:
        return "no 'rerun' executable found"
    if not path.is_file() or path.stat().st_size == 0:
        return None
    tmp = path.with_name(f".{path.name}.compacting")
    try:
        done = subprocess.run([exe, "rrd", "optimize", str(path), "-o", str(tmp)],
                              stdin=subprocess.DEVNULL, stdout=subprocess.DEVNULL,
                              stderr=subprocess.PIPE, timeout=timeout_s, check=False)
        if done.returncode != 0 or not tmp.is_file() or tmp.stat().st_size == 0:
            last = done.stderr.decode(errors="replace").strip().splitlines()[-1:]
            return f"rerun rrd optimize exited with {done.returncode}: {' '.join(last)}"
        os.replace(tmp, path)
    except (OSError, subprocess.TimeoutExpired) as err:
        return str(err)
    finally:
        tmp.unlink(missing_ok=True)
    return None


def reachable(endpoint: Endpoint, timeout: float = PROBE_TIMEOUT_S) -> str | None:
    """None if a TCP connection to the viewer's port opens, else the reason."""
    try:
        with socket.create_connection((endpoint.host, endpoint.port), timeout=timeout):
            return None
    except OSError as err:
        return err.strerror or str(err) or type(err).__name__


def _viewer_executable() -> str | None:
    beside = Path(sys.executable).parent / "rerun"
    if beside.exists():
        return str(beside)
    return shutil.which("rerun")


def plan_stream(options: RerunOptions, run_dir: Path | None) -> StreamPlan | None:
    """Decide where the stream goes; None when the options say ``off``.

    Starts the viewer for ``spawn`` and probes the viewer's address; a viewer that cannot be
    started or reached becomes a warning and the ``.rrd`` file. Creates the file's folder.

    Raises:
        VizError: the ``.rrd`` file cannot be created.
    """
    if not options.enabled:
        return None
    plan = StreamPlan(mode=options.resolved_mode())
    if plan.mode in (RerunMode.SPAWN, RerunMode.CONNECT):
        endpoint = _viewer(options, plan)
        if endpoint is not None:
            plan.viewer_url = endpoint.url
    if plan.viewer_url is None or options.file is not None:
        if plan.viewer_url is None:
            plan.mode = RerunMode.SAVE
        path = options.file_path(run_dir)
        try:
            path.parent.mkdir(parents=True, exist_ok=True)
            path.touch()
        except OSError as err:
            raise VizError(f"--rerun-file: cannot write {path}: {err.strerror or err}") from err
        plan.file = path
    return plan


def open_plan(plan: StreamPlan, recording_name: str | None = None, blueprint: Any = None,
              application_id: str = APPLICATION_ID) -> VizStream:
    """Open an explicit ``RecordingStream`` to the plan's viewer and/or file.

    Args:
        plan: from :func:`plan_stream`.
        recording_name: shown in the viewer's recording list.
        blueprint: an ``rerun.blueprint.Blueprint`` to send as the default layout.
        application_id: the rerun application id; runs of one id share a viewer layout.
    """
    import rerun as rr

    rec = rr.RecordingStream(application_id, recording_id=uuid.uuid4())
    sinks: list[Any] = []
    if plan.viewer_url:
        sinks.append(rr.GrpcSink(plan.viewer_url))
    if plan.file:
        sinks.append(rr.FileSink(plan.file))
    rec.set_sinks(*sinks)
    if recording_name:
        rec.send_recording_name(recording_name)
    if blueprint is not None:
        rec.send_blueprint(blueprint, make_active=True, make_default=True)
    return VizStream(rec=rec, plan=plan)


def open_stream(
    options: RerunOptions,
    run_dir: Path | None,
    recording_name: str | None = None,
    blueprint: Any = None,
    application_id: str = APPLICATION_ID,
) -> VizStream | None:
    """Plan and open the stream the options ask for, in this process; None for ``off``.

    Raises:
        VizError: the ``.rrd`` file cannot be created.
    """
    plan = plan_stream(options, run_dir)
    if plan is None:
        return None
    return open_plan(plan, recording_name, blueprint, application_id)


def _viewer(options: RerunOptions, plan: StreamPlan) -> Endpoint | None:
    """The endpoint to stream to, having started the viewer for spawn; None: fall back."""
    endpoint = options.endpoint()
    mode = plan.mode
    if mode is RerunMode.SPAWN and reachable(endpoint, timeout=0.2) is not None:
        problem = _spawn_viewer(endpoint)
        if problem is not None:
            return _fallback(plan, f"cannot start a rerun viewer: {problem}")
    reason = reachable(endpoint)
    if reason is not None:
        what = "started" if mode is RerunMode.SPAWN else "reachable"
        return _fallback(plan, f"rerun viewer at {endpoint.url} is not {what} ({reason})")
    return endpoint


def _spawn_viewer(endpoint: Endpoint) -> str | None:
    """Start a detached viewer listening on the endpoint's port; None once it listens.

    Its output goes to /dev/null and it runs in its own session, so it neither holds the
    command's terminal or pipe open nor dies with the command.
    """
    exe = _viewer_executable()
    if exe is None:
        return "no 'rerun' executable found"
    limit = os.environ.get("HG_RERUN_MEMORY_LIMIT", VIEWER_MEMORY_LIMIT)
    cmd = [exe, f"--port={endpoint.port}", f"--memory-limit={limit}", "--hide-welcome-screen",
           "--expect-data-soon"]
    env = {**os.environ, "RERUN_APP_ONLY": "true"}
    try:
        proc = subprocess.Popen(cmd, stdin=subprocess.DEVNULL, stdout=subprocess.DEVNULL,
                                stderr=subprocess.DEVNULL, start_new_session=True, env=env)
    except OSError as err:
        return f"{exe}: {err.strerror or err}"
    deadline = time.monotonic() + SPAWN_TIMEOUT_S
    while time.monotonic() < deadline:
        if reachable(endpoint, timeout=0.2) is None:
            return None
        if proc.poll() is not None:
            return f"the viewer exited with code {proc.returncode}"
        time.sleep(0.1)
    return f"the viewer did not listen on port {endpoint.port} within {SPAWN_TIMEOUT_S:g} s"


def _fallback(plan: StreamPlan, message: str) -> Endpoint | None:
    message += "; saving the stream to a file instead"
    plan.warnings.append(message)
    log.warning(message)
    return None  # no endpoint: the caller saves to the file
