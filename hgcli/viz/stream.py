"""Opening an explicit rerun ``RecordingStream`` where the options say, with the fallbacks.

Never the global recording: every logger in :mod:`hgcli.viz` receives the stream it writes to.
A viewer that cannot be reached (connect) or started (spawn) is not an error: the stream is
saved to the ``.rrd`` file instead and a warning is logged, so nothing of the run is lost.
"""

from __future__ import annotations

import logging
import shutil
import socket
import sys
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


class VizError(HgError):
    """The rerun stream cannot be written at all (not even to a file)."""


@dataclass
class VizStream:
    """An open rerun stream and where it goes.

    Attributes:
        rec: the explicit ``rerun.RecordingStream``.
        mode: the mode in effect (``auto`` resolved, ``save`` after a fallback).
        viewer_url: the viewer streamed to, or None.
        file: the ``.rrd`` written, or None.
        warnings: what went differently from the options (one line each).
    """

    rec: rr.RecordingStream
    mode: RerunMode
    viewer_url: str | None = None
    file: Path | None = None
    warnings: list[str] = field(default_factory=list)
    closed: bool = False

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
        return {"mode": self.mode.value, "viewer": self.viewer_url,
                "file": None if self.file is None else str(self.file),
                "warnings": list(self.warnings)}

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


def open_stream(
    options: RerunOptions,
    run_dir: Path | None,
    recording_name: str | None = None,
    blueprint: Any = None,
    application_id: str = APPLICATION_ID,
) -> VizStream | None:
    """Open the stream the options ask for; None when they say ``off``.

    Args:
        options: the command's rerun options.
        run_dir: the run folder (where ``rerun.rrd`` goes by default).
        recording_name: shown in the viewer's recording list.
        blueprint: an ``rerun.blueprint.Blueprint`` to send as the default layout.
        application_id: the rerun application id; runs of one id share a viewer layout.

    Raises:
        VizError: the ``.rrd`` file cannot be created.
    """
    if not options.enabled:
        return None
    import rerun as rr

    mode = options.resolved_mode()
    rec = rr.RecordingStream(application_id, recording_id=uuid.uuid4())
    stream = VizStream(rec=rec, mode=mode)
    sinks: list[Any] = []
    if mode in (RerunMode.SPAWN, RerunMode.CONNECT):
        endpoint = _viewer(options, mode, stream)
        if endpoint is not None:
            stream.viewer_url = endpoint.url
            sinks.append(rr.GrpcSink(endpoint.url))
    if stream.viewer_url is None or options.file is not None:
        if stream.viewer_url is None:
            stream.mode = RerunMode.SAVE
        path = options.file_path(run_dir)
        try:
            path.parent.mkdir(parents=True, exist_ok=True)
            path.touch()
        except OSError as err:
            raise VizError(f"--rerun-file: cannot write {path}: {err.strerror or err}") from err
        stream.file = path
        sinks.append(rr.FileSink(path))
    rec.set_sinks(*sinks)
    if recording_name:
        rec.send_recording_name(recording_name)
    if blueprint is not None:
        rec.send_blueprint(blueprint, make_active=True, make_default=True)
    return stream


def _viewer(options: RerunOptions, mode: RerunMode, stream: VizStream) -> Endpoint | None:
    """The endpoint to stream to, having started the viewer for spawn; None: fall back."""
    endpoint = options.endpoint()
    if mode is RerunMode.SPAWN:
        from rerun._spawn import _spawn_viewer  # the SDK's own spawn, without connecting

        exe = _viewer_executable()
        if exe is None:
            return _fallback(stream, "cannot start a rerun viewer: no 'rerun' executable found")
        if reachable(endpoint, timeout=0.2) is not None:
            try:
                _spawn_viewer(port=endpoint.port, executable_path=exe, hide_welcome_screen=True)
            except Exception as err:  # the SDK raises bare errors when the viewer fails
                return _fallback(stream, f"cannot start a rerun viewer: {err}")
    reason = reachable(endpoint)
    if reason is not None:
        what = "started" if mode is RerunMode.SPAWN else "reachable"
        return _fallback(stream, f"rerun viewer at {endpoint.url} is not {what} ({reason})")
    return endpoint


def _fallback(stream: VizStream, message: str) -> None:
    message += "; saving the stream to a file instead"
    stream.warnings.append(message)
    log.warning(message)
    return None
