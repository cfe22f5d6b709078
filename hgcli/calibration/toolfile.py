"""Writing the calibrated tool file: validated by the model `hg guide` loads, replaced atomically.

The file is written to a temporary file in the destination's folder, read back and validated
as a :class:`~hgcli.config.ToolConfig`, then moved over the destination with ``os.replace``
(atomic on one file system): a reader sees the old file or the new one, never half of one, and
a failure leaves the old file as it was. Fields the calibration does not identify (sensor pose,
TCP, grip, inertia, name) are kept from the input tool; comments of an input file are not.
"""

from __future__ import annotations

import os
import tempfile
from pathlib import Path
from typing import Any

import tomli_w

from hgcli.config import ToolConfig, load
from hgcli.errors import ConfigError


def _rounded(value: Any, digits: int = 7) -> Any:
    if isinstance(value, float):
        return float(f"{value:.{digits}g}")
    if isinstance(value, list):
        return [_rounded(v, digits) for v in value]
    if isinstance(value, dict):
        return {k: _rounded(v, digits) for k, v in value.items()}
    return value


def _without_none(value: Any) -> Any:
    if isinstance(value, dict):
        return {k: _without_none(v) for k, v in value.items() if v is not None}
    if isinstance(value, list):
        return [_without_none(v) for v in value]
    return value


def _literal(value: Any) -> str:
    """A TOML value; arrays on one line (tomli_w writes one element per line)."""
    if isinstance(value, list) and not any(isinstance(v, list | dict) for v in value):
        return "[" + ", ".join(_literal(v) for v in value) + "]"
    return tomli_w.dumps({"v": value})[len("v = "):].rstrip("\n")


def _table(data: dict[str, Any], name: str) -> list[str]:
    lines = [f"[{name}]"] if name else []
    lines += [f"{tomli_w.dumps({k: 0}).split(' = ')[0]} = {_literal(v)}"
              for k, v in data.items() if not isinstance(v, dict)]
    for k, v in data.items():
        if isinstance(v, dict):
            lines += ["", *_table(v, f"{name}.{k}" if name else k)]
    return lines


def tool_toml(tool: ToolConfig, header: str = "") -> str:
    """The TOML text of ``tool`` (floats to 7 significant digits), with ``header`` comment lines."""
    data = _rounded(_without_none(tool.model_dump()))
    lines = [f"# {line}" if line else "#" for line in header.splitlines()]
    return "\n".join(lines + _table(data, "")) + "\n"


def _mode_for(path: Path) -> int:
    """The existing file's permissions, or the usual ones for a new file (0666 less umask)."""
    if path.exists():
        return path.stat().st_mode & 0o777
    umask = os.umask(0)
    os.umask(umask)
    return 0o666 & ~umask


def write_tool_file(tool: ToolConfig, path: Path, header: str = "") -> Path:
    """Write ``tool`` to ``path`` atomically, after validating what was written.

    Raises:
        ConfigError: the folder cannot be written, or the written file does not validate
            (the destination is then untouched).
    """
    path = Path(path)
    folder = path.parent if str(path.parent) else Path(".")
    if not folder.is_dir():
        raise ConfigError(str(path), [f"folder {folder} does not exist"])
    try:
        fd, tmp_name = tempfile.mkstemp(prefix=f".{path.name}.", suffix=".tmp", dir=folder)
    except OSError as err:
        raise ConfigError(str(path), [f"cannot write in {folder}: {err.strerror}"]) from err
    tmp = Path(tmp_name)
    try:
        with os.fdopen(fd, "w", encoding="utf-8") as fh:
            fh.write(tool_toml(tool, header))
            fh.flush()
            os.fsync(fh.fileno())
        load(ToolConfig, tmp)
        os.chmod(tmp, _mode_for(path))
        os.replace(tmp, path)
    except OSError as err:
        raise ConfigError(str(path), [f"cannot write: {err.strerror}"]) from err
    finally:
        if tmp.exists():
            tmp.unlink()
    return path
