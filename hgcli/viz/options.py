"""Where a command's rerun stream goes: the shared ``--rerun`` options of every command.

This module does not import rerun (``import rerun`` costs most of a second), so a command can
declare the options and decide whether to log at all before paying for it.

Modes:

- ``auto`` (default): ``spawn`` when a display is present (``DISPLAY`` or ``WAYLAND_DISPLAY``),
  otherwise ``save``;
- ``spawn``: start a local viewer (or use the one already listening) and stream to it;
- ``save``: write a ``.rrd`` file, by default ``<run folder>/rerun.rrd``;
- ``connect``: stream to a viewer on another machine (``--rerun-url``); when it cannot be
  reached the stream is saved to the file instead, with a warning;
- ``off``: no rerun at all.

With ``spawn`` or ``connect``, an explicit ``--rerun-file`` also keeps a copy in that file.
"""

from __future__ import annotations

import os
from collections.abc import Mapping
from dataclasses import dataclass
from enum import StrEnum
from pathlib import Path
from typing import NamedTuple
from urllib.parse import urlsplit

import typer

from hgcli.errors import ConfigError

DEFAULT_PORT = 9876
DEFAULT_URL = f"rerun+http://127.0.0.1:{DEFAULT_PORT}/proxy"
DEFAULT_FILE_NAME = "rerun.rrd"
_SCHEMES = ("rerun", "rerun+http", "rerun+https")


class RerunMode(StrEnum):
    """Where the stream goes (see the module docstring)."""

    AUTO = "auto"
    SPAWN = "spawn"
    SAVE = "save"
    CONNECT = "connect"
    OFF = "off"


MODE = typer.Option(
    RerunMode.AUTO, "--rerun", case_sensitive=False,
    help="Live view in rerun: auto (a viewer when a display is present, else a .rrd in the run "
         "folder), spawn (local viewer), save (.rrd file), connect (viewer at --rerun-url; "
         "unreachable: saves the file instead), off.")
FILE = typer.Option(
    None, "--rerun-file",
    help="The .rrd to write (default RUN/rerun.rrd); with spawn or connect, a copy is kept there.")
URL = typer.Option(
    None, "--rerun-url",
    help=f"Viewer to connect to: host[:port] or a rerun URL (default {DEFAULT_URL}); "
         "implies --rerun connect when --rerun is auto.")


class Endpoint(NamedTuple):
    """A viewer's gRPC address."""

    url: str  # rerun+http://host:port/proxy
    host: str
    port: int


@dataclass(frozen=True)
class RerunOptions:
    """The rerun options of one command, as given.

    Attributes:
        mode: where to stream.
        file: the ``.rrd`` path, or None for ``<run folder>/rerun.rrd``.
        url: the viewer address for ``connect`` (host[:port] or a rerun URL), or None.
    """

    mode: RerunMode = RerunMode.AUTO
    file: Path | None = None
    url: str | None = None

    @classmethod
    def from_cli(cls, mode: RerunMode | str = RerunMode.AUTO, file: Path | None = None,
                 url: str | None = None) -> RerunOptions:
        """Build and check the options from the command line values.

        Raises:
            ConfigError: an unknown mode or a malformed ``--rerun-url``.
        """
        try:
            mode = RerunMode(str(getattr(mode, "value", mode)).lower())
        except ValueError:
            names = ", ".join(m.value for m in RerunMode)
            raise ConfigError("--rerun", [f"{mode!r} is not one of {names}"]) from None
        if url is not None:
            parse_url(url)
            if mode is RerunMode.AUTO:
                mode = RerunMode.CONNECT
        if file is not None and mode is not RerunMode.OFF:
            check_file(Path(file))
        return cls(mode, None if file is None else Path(file), url)

    @property
    def enabled(self) -> bool:
        return self.mode is not RerunMode.OFF

    def resolved_mode(self, env: Mapping[str, str] | None = None) -> RerunMode:
        """``auto`` made concrete: ``spawn`` with a display, else ``save``."""
        if self.mode is not RerunMode.AUTO:
            return self.mode
        return RerunMode.SPAWN if display_available(env) else RerunMode.SAVE

    def file_path(self, run_dir: Path | None) -> Path:
        """The ``.rrd`` this run writes when it saves (``--rerun-file`` or the run folder's)."""
        if self.file is not None:
            return self.file
        return (Path(run_dir) if run_dir is not None else Path.cwd()) / DEFAULT_FILE_NAME

    def endpoint(self) -> Endpoint:
        return parse_url(self.url or DEFAULT_URL)


def check_file(path: Path) -> None:
    """Refuse, before anything runs, a ``--rerun-file`` that cannot be a ``.rrd`` file: a
    folder (rerun's writer then waited for ever when the run closed), a FIFO or a device (it
    would block).

    Raises:
        ConfigError: naming ``--rerun-file`` and what is wrong.
    """
    if path.is_dir():
        raise ConfigError("--rerun-file", [f"{path} is a folder; give a file, e.g. "
                                           f"{path / DEFAULT_FILE_NAME}"])
    if path.exists() and not path.is_file():
        raise ConfigError("--rerun-file", [f"{path} is not a regular file (a FIFO or a device)"])


def display_available(env: Mapping[str, str] | None = None) -> bool:
    """Whether a graphical display is present (``DISPLAY`` or ``WAYLAND_DISPLAY`` set)."""
    env = os.environ if env is None else env
    return bool(env.get("DISPLAY") or env.get("WAYLAND_DISPLAY"))


def parse_url(text: str) -> Endpoint:
    """A viewer address: ``host``, ``host:port`` or ``rerun[+http|+https]://host[:port]/proxy``.

    Raises:
        ConfigError: naming ``--rerun-url`` and what is wrong.
    """
    raw = text.strip()
    if not raw:
        raise _bad_url("empty address")
    parts = urlsplit(raw if "://" in raw else f"rerun+http://{raw}")
    if parts.scheme not in _SCHEMES:
        expected = ", ".join(s + "://" for s in _SCHEMES)
        raise _bad_url(f"scheme {parts.scheme!r} in {text!r}; expected one of {expected}")
    try:
        port = parts.port
    except ValueError:
        raise _bad_url(f"bad port in {text!r}") from None
    host = parts.hostname
    if not host:
        raise _bad_url(f"no host in {text!r}")
    if parts.path not in ("", "/", "/proxy"):
        raise _bad_url(f"path {parts.path!r} in {text!r}; a viewer listens on /proxy")
    port = DEFAULT_PORT if port is None else port
    netloc = f"[{host}]" if ":" in host else host
    return Endpoint(f"{parts.scheme}://{netloc}:{port}/proxy", host, port)


def _bad_url(problem: str) -> ConfigError:
    return ConfigError("--rerun-url", [problem])
