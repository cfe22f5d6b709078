"""The run recording: a columnar CSV file that `hg evaluate` reads.

Format (``recording.csv``, documented in ``docs/recording-format.md``):

- line 1: ``# hgcli-recording v1 `` followed by a JSON object of metadata (tool, config, robot,
  wrench source, rate, start time);
- line 2: the comma-separated column names (:data:`COLUMNS`);
- then one row per control tick, every value a float written with 17 significant digits.

Each row is formatted when it is written (one ``%`` of a line template, tens of microseconds),
so the cost is the same at every tick instead of a block's worth (milliseconds) at every
block. Rows are appended in blocks and flushed, so a run that is killed keeps all but its last
block; a reader drops an incomplete last line with a warning. A block is one write of whole lines: a
Ctrl-C or SIGTERM that arrives during it is taken after it, a write that fails part-way (a full
disk) is cut back to the last whole block, so no row is written twice and no line is torn.
"""

from __future__ import annotations

import contextlib
import itertools
import json
import logging
import os
import re
import signal
import stat
import threading
import warnings
from collections.abc import Iterator
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np
from numpy.typing import NDArray

from hgcli.errors import RecordingError

log = logging.getLogger(__name__)

MAGIC = "# hgcli-recording"
VERSION = 1

_W = ["fx", "fy", "fz", "tx", "ty", "tz"]


#: A simulator's ground truth, after every other column (``hgcli.plugin_api.Truth``): the TCP
#: pose from the physics and the operator's wrench (base frame, moment about the grip point).
#: ``nan`` where the robot has no truth (a real robot); older recordings lack them.
TRUE_TCP_COLUMNS: tuple[str, ...] = tuple(
    f"true_tcp_{c}" for c in ("x", "y", "z", "qw", "qx", "qy", "qz")
)
TRUE_HAND_COLUMNS: tuple[str, ...] = tuple(f"true_hand_{c}" for c in _W)
TRUTH_COLUMNS: tuple[str, ...] = TRUE_TCP_COLUMNS + TRUE_HAND_COLUMNS


def columns(n_joints: int) -> tuple[str, ...]:
    """The column names `hg guide` writes for an arm with ``n_joints`` joints.

    :func:`base_columns`, then :data:`TRUTH_COLUMNS`.
    """
    return base_columns(n_joints) + TRUTH_COLUMNS


def base_columns(n_joints: int) -> tuple[str, ...]:
    """The columns every recording of an arm with ``n_joints`` joints has, older ones included.

    Joints are numbered from 1 in the columns (``q_meas_1`` ...); their names are in the
    header's metadata (``joints``).
    """
    joints = [f"{i}" for i in range(1, n_joints + 1)]
    return tuple(
        ["t", "tick_compute", "tick_period"]
        + [f"q_meas_{j}" for j in joints]
        + [f"q_cmd_{j}" for j in joints]
        + ["tcp_x", "tcp_y", "tcp_z", "tcp_qw", "tcp_qx", "tcp_qy", "tcp_qz"]
        + [f"raw_{c}" for c in _W]
        + [f"hand_{c}" for c in _W]
        + [f"hand_base_{c}" for c in _W]
        + ["axis", "rotation", "vx", "vy", "vz", "wx", "wy", "wz"]
        + ["sigma_min", "speed_scale", "wrench_fresh", "event_record"]
    )


#: The columns every recording of a 7-joint arm (the iiwa's) has, for code and tests that build
#: rows by hand; a recording of them alone reads as one without truth. `hg guide` writes
#: ``columns(7)``: these, then :data:`TRUTH_COLUMNS` (so :data:`INDEX` holds for both).
COLUMNS: tuple[str, ...] = base_columns(7)
INDEX = {name: i for i, name in enumerate(COLUMNS)}


def _write(fd: int, data: memoryview) -> int:
    """One ``os.write`` (a seam for tests that simulate a full disk or an interrupt)."""
    return os.write(fd, data)


@contextlib.contextmanager
def _signals_deferred() -> Iterator[None]:
    """Ctrl-C and SIGTERM arriving inside are delivered when it ends (main thread only)."""
    if threading.current_thread() is not threading.main_thread():
        yield
        return
    caught: list[int] = []

    def defer(signum: int, frame: object) -> None:
        caught.append(signum)

    previous = {sig: signal.signal(sig, defer) for sig in (signal.SIGINT, signal.SIGTERM)}
    try:
        yield
    finally:
        for sig, handler in previous.items():
            signal.signal(sig, handler)
        if caught:  # the handler that was there runs now, outside the block
            signal.raise_signal(caught[0])


class RecordingWriter:
    """Appends rows to a recording; writes every ``block`` rows and on close.

    A block is written with :func:`_signals_deferred` as whole lines; when the write fails
    (``OSError``, e.g. ENOSPC) the file is cut back to the end of the last whole block, the
    writer stops writing (what is in the file stays) and :class:`RecordingError` is raised.
    Any other exception during the write (a ``KeyboardInterrupt``) also cuts the file back,
    and keeps the rows for :meth:`close`, so they are written once.
    """

    def __init__(
        self,
        path: Path,
        meta: dict[str, Any],
        block: int = 250,
        columns: tuple[str, ...] = COLUMNS,
    ) -> None:
        self.path = path
        self.columns = columns
        self._rows: list[str] = []  # formatted lines not yet in the file
        self._line = ",".join(["%.17g"] * len(columns)) + "\n"  # what np.savetxt writes
        self._block = block
        self.count = 0
        self.failed: str | None = None  # why writing stopped (then nothing more is written)
        self._size = 0  # bytes of whole lines in the file
        try:
            path.parent.mkdir(parents=True, exist_ok=True)
            self._fh = open(path, "wb", buffering=0)  # noqa: SIM115
        except OSError as err:
            raise RecordingError(f"{path}: cannot write: {err.strerror or err}") from err
        header = f"{MAGIC} v{VERSION} {json.dumps(meta, default=_jsonable)}\n"
        self._append(header + ",".join(columns) + "\n")

    def write(self, row: NDArray[np.float64]) -> None:
        if row.shape != (len(self.columns),):
            raise RecordingError(
                f"{self.path}: a row of {row.shape} values for {len(self.columns)} columns"
            )
        if self.failed is not None:
            raise RecordingError(f"{self.path}: {self.failed}")
        self._rows.append(self._line % tuple(row.tolist()))
        self.count += 1
        if len(self._rows) >= self._block:
            self.flush()

    def flush(self) -> None:
        if self._rows and self.failed is None:
            self._append("".join(self._rows), len(self._rows))

    def _append(self, text: str, rows: int = 0) -> None:
        """Write ``text`` (whole lines) at the end of the file, then drop ``rows`` buffered
        rows; all or nothing."""
        data = memoryview(text.encode("utf-8"))
        with _signals_deferred():
            try:
                done = 0
                while done < len(data):
                    done += _write(self._fh.fileno(), data[done:])
            except BaseException as err:
                self._cut_back()
                if isinstance(err, OSError):
                    self.failed = f"cannot write: {err.strerror or err}"
                    self.count -= len(self._rows)
                    self._rows.clear()
                    raise RecordingError(f"{self.path}: {self.failed}") from err
                raise
            self._size += len(data)
            del self._rows[:rows]

    def _cut_back(self) -> None:
        with contextlib.suppress(OSError):
            os.ftruncate(self._fh.fileno(), self._size)
            os.lseek(self._fh.fileno(), self._size, os.SEEK_SET)

    def close(self) -> None:
        if not self._fh.closed:
            try:
                self.flush()
            finally:
                self._fh.close()

    def __enter__(self) -> RecordingWriter:
        return self

    def __exit__(self, *exc: object) -> None:
        self.close()


def _jsonable(value: Any) -> Any:
    if isinstance(value, np.ndarray):
        return value.tolist()
    if isinstance(value, (np.floating, np.integer)):
        return value.item()
    if isinstance(value, Path):
        return str(value)
    return str(value)


@dataclass(frozen=True)
class Recording:
    """A recording read back: metadata and one array per column."""

    path: Path
    meta: dict[str, Any]
    data: NDArray[np.float64]  # rows x columns
    columns: tuple[str, ...]

    def __getitem__(self, name: str) -> NDArray[np.float64]:
        try:
            return self.data[:, self.columns.index(name)]
        except ValueError:
            raise RecordingError(f"{self.path}: no column {name!r}") from None

    def block(self, prefix: str, names: list[str]) -> NDArray[np.float64]:
        return np.column_stack([self[f"{prefix}{n}"] for n in names])

    @property
    def n_joints(self) -> int:
        return sum(1 for c in self.columns if c.startswith("q_meas_"))

    @property
    def joint_names(self) -> tuple[str, ...]:
        """The arm's joint names from the header (numbers for recordings without them)."""
        return _joint_names(self.meta, self.columns)

    @property
    def q_measured(self) -> NDArray[np.float64]:
        return self.block("q_meas_", [str(i) for i in range(1, self.n_joints + 1)])

    @property
    def q_commanded(self) -> NDArray[np.float64]:
        return self.block("q_cmd_", [str(i) for i in range(1, self.n_joints + 1)])

    @property
    def time(self) -> NDArray[np.float64]:
        return self["t"]

    @property
    def tcp_position(self) -> NDArray[np.float64]:
        return self.block("tcp_", ["x", "y", "z"])

    @property
    def tcp_quaternion(self) -> NDArray[np.float64]:
        return self.block("tcp_", ["qw", "qx", "qy", "qz"])

    @property
    def truth_rows(self) -> int:
        """How many rows hold a finite true TCP pose (0: no truth columns, or all ``nan``)."""
        if not all(c in self.columns for c in TRUE_TCP_COLUMNS) or len(self) == 0:
            return 0
        pose = self.block("", list(TRUE_TCP_COLUMNS))
        return int(np.count_nonzero(np.all(np.isfinite(pose), axis=1)))

    @property
    def has_truth(self) -> bool:
        """True when every row holds the simulator's true TCP pose (see :data:`TRUTH_COLUMNS`).

        A recording without the columns (older, or written by hand), or with ``nan`` in any row
        (a real robot), reads as "no truth".
        """
        return len(self) > 0 and self.truth_rows == len(self)

    @property
    def true_tcp_position(self) -> NDArray[np.float64] | None:
        """The TCP's true position N x 3 [m] (the physics'), or None without truth."""
        return self.block("", list(TRUE_TCP_COLUMNS[:3])) if self.has_truth else None

    @property
    def true_tcp_quaternion(self) -> NDArray[np.float64] | None:
        """The TCP's true orientation N x 4 (w, x, y, z), or None without truth."""
        return self.block("", list(TRUE_TCP_COLUMNS[3:])) if self.has_truth else None

    @property
    def true_hand_wrench_base(self) -> NDArray[np.float64] | None:
        """The operator's true wrench N x 6 (base frame, moment about the grip point [N, N·m]),
        or None when the columns are missing or any row is ``nan`` (no simulated operator)."""
        if not all(c in self.columns for c in TRUE_HAND_COLUMNS) or len(self) == 0:
            return None
        w = self.block("", list(TRUE_HAND_COLUMNS))
        return w if bool(np.all(np.isfinite(w))) else None

    def __len__(self) -> int:
        return self.data.shape[0]


def _joint_names(meta: dict[str, Any], columns: tuple[str, ...]) -> tuple[str, ...]:
    """The arm's joint names from the header (numbers for recordings without them)."""
    n_joints = sum(1 for c in columns if c.startswith("q_meas_"))
    names = meta.get("joints")
    if isinstance(names, list) and len(names) == n_joints:
        return tuple(str(n) for n in names)
    return tuple(str(i) for i in range(1, n_joints + 1))


#: Rows the streaming reader parses at a time: about 1.3 kB of text and 0.5 kB of floats a
#: row of a 7-joint arm, so a few MB whatever the length of the run.
CHUNK_ROWS = 1024


class RecordingReader:
    """A recording opened for reading in chunks of rows, in bounded memory.

    The header (``meta``, ``columns``) is read and checked when it is opened; :meth:`chunks`
    then yields the rows, ``rows`` at a time, as float arrays (rows x columns). The rows are
    those :func:`read_recording` returns, with the same checks: a truncated last row is dropped
    with a warning, a corrupt row raises :class:`RecordingError` when its chunk is reached.
    Use it as a context manager (``with RecordingReader(path) as reader:``).

    Raises:
        RecordingError: missing or foreign file, unknown version, no column header.
    """

    def __init__(self, path: Path) -> None:
        self.path = Path(path)
        try:
            if not stat.S_ISREG(os.stat(path).st_mode):  # a FIFO would block, a device stream
                raise RecordingError(f"{path}: not a regular file, expected a recording")
            self._fh = open(path, encoding="utf-8")  # noqa: SIM115 (closed by close())
        except FileNotFoundError as err:
            raise RecordingError(f"{path}: no such recording") from err
        except OSError as err:
            raise RecordingError(f"{path}: cannot read recording: {err}") from err
        self.lines_parsed = 0  # lines of the body given to the parser so far
        self.rows_read = 0  # rows they held
        try:
            self.meta, self.columns = self._header()
        except BaseException:
            self._fh.close()
            raise

    def _readline(self) -> str:
        try:
            return self._fh.readline()
        except (OSError, UnicodeDecodeError) as err:
            raise RecordingError(f"{self.path}: cannot read recording: {err}") from err

    def _header(self) -> tuple[dict[str, Any], tuple[str, ...]]:
        path = self.path
        first = self._readline().removesuffix("\n")
        if not first.startswith(MAGIC):
            raise RecordingError(f"{path}: not an hgcli recording (first line {first[:40]!r})")
        head = first[len(MAGIC) :].strip()
        version_text, _, meta_text = head.partition(" ")
        if version_text != f"v{VERSION}":
            raise RecordingError(
                f"{path}: recording format {version_text!r}; this hg reads v{VERSION}"
            )
        try:
            meta = json.loads(meta_text) if meta_text else {}
        except (json.JSONDecodeError, RecursionError) as err:  # RecursionError: nested deeply
            raise RecordingError(f"{path}: corrupt recording metadata: {err}") from err
        header = self._readline().removesuffix("\n")
        if not header:
            raise RecordingError(f"{path}: recording has no column header")
        return meta, tuple(header.split(","))

    @property
    def joint_names(self) -> tuple[str, ...]:
        """As :attr:`Recording.joint_names`."""
        return _joint_names(self.meta, self.columns)

    def index(self, names: list[str] | tuple[str, ...]) -> list[int]:
        """The positions of the columns ``names``.

        Raises:
            RecordingError: a column is missing (as :meth:`Recording.__getitem__`).
        """
        for name in names:
            if name not in self.columns:
                raise RecordingError(f"{self.path}: no column {name!r}")
        return [self.columns.index(n) for n in names]

    def _lines(self, rows: int) -> list[str]:
        try:
            return list(itertools.islice(self._fh, rows))
        except (OSError, UnicodeDecodeError) as err:
            raise RecordingError(f"{self.path}: cannot read recording: {err}") from err

    def chunks(self, rows: int = CHUNK_ROWS) -> Iterator[NDArray[np.float64]]:
        """The rows of the recording, at most ``rows`` at a time (rows x columns, float64)."""
        width = len(self.columns)
        rows = max(1, rows)
        parsed = 0  # lines given to the parser before this chunk (for the row numbers)
        pending = self._lines(1)
        while pending:
            batch = pending + self._lines(rows - 1)
            pending = self._lines(1)  # one line ahead: is the batch's last line the file's?
            if not pending:
                last = batch[-1]
                if not last.endswith("\n") or len(last[:-1].split(",")) != width:
                    warnings.warn(
                        f"{self.path}: truncated recording, last row dropped", stacklevel=2
                    )
                    batch.pop()
            lines = [line for line in batch if line != "\n"]
            data = self._parse(lines, parsed)
            parsed += len(lines)
            self.lines_parsed = parsed
            del batch
            if data is not None:
                self.rows_read += len(data)
                yield data

    def rows_at(self, indices: NDArray[np.int_], parse_all: bool = False) -> NDArray[np.float64]:
        """The rows numbered ``indices`` (ascending, from 0, as :meth:`chunks` numbers them),
        parsing only their lines: a second pass over a recording read once with
        :meth:`chunks` (whose warnings it does not repeat).

        A row is a line :meth:`chunks` gives the parser; that holds when every such line was a
        row (``rows_read == lines_parsed`` after the first pass: no comment lines). Otherwise
        give ``parse_all``: every chunk is parsed again and the rows picked from them.
        """
        width = len(self.columns)
        wanted = [int(i) for i in indices]
        if not wanted:
            return np.zeros((0, width))
        if parse_all:
            with warnings.catch_warnings():
                warnings.simplefilter("ignore", UserWarning)
                picked_rows, start = [], 0
                for chunk in self.chunks():
                    here = [i - start for i in wanted if start <= i < start + len(chunk)]
                    picked_rows.append(chunk[here])
                    start += len(chunk)
            return np.concatenate(picked_rows)
        picked: list[str] = []
        k, w = 0, 0
        try:
            line = self._fh.readline()
            while line and w < len(wanted):
                following = self._fh.readline()
                whole = bool(following) or (
                    line.endswith("\n") and len(line[:-1].split(",")) == width
                )
                if line != "\n" and whole:
                    if k == wanted[w]:
                        picked.append(line)
                        w += 1
                    k += 1
                line = following
        except (OSError, UnicodeDecodeError) as err:
            raise RecordingError(f"{self.path}: cannot read recording: {err}") from err
        data = self._parse(picked, 0)
        return np.zeros((0, width)) if data is None else data

    def _parse(self, lines: list[str], before: int) -> NDArray[np.float64] | None:
        """The rows of ``lines``; a parse error names its row as in the whole body (the
        ``before`` lines parsed before these added to numpy's row number)."""
        if not lines:
            return None
        try:
            with warnings.catch_warnings():
                # a chunk of comment lines only is no data here, not a warning
                warnings.filterwarnings("ignore", "loadtxt: input contained no data")
                data = np.loadtxt(lines, delimiter=",", ndmin=2)
        except ValueError as err:
            text = re.sub(r"\bat row (\d+)", lambda m: f"at row {int(m[1]) + before}", str(err))
            raise RecordingError(f"{self.path}: corrupt recording row: {text}") from err
        if data.shape[0] == 0:
            return None
        if data.shape[1] != len(self.columns):
            raise RecordingError(
                f"{self.path}: rows have {data.shape[1]} values, expected {len(self.columns)}"
            )
        return data

    def close(self) -> None:
        self._fh.close()

    def __enter__(self) -> RecordingReader:
        return self

    def __exit__(self, *exc: object) -> None:
        self.close()


def read_recording(path: Path) -> Recording:
    """Read a recording; a truncated last row is dropped with a warning.

    The rows are parsed in chunks (:class:`RecordingReader`): the peak memory is about twice
    the array returned (0.5 kB a row of a 7-joint arm), not the file's text several times over.

    Raises:
        RecordingError: missing or foreign file, unknown version, no complete row header.
    """
    with RecordingReader(path) as reader:
        parts = list(reader.chunks())
    width = len(reader.columns)
    data = np.concatenate(parts) if parts else np.zeros((0, width))
    del parts
    return Recording(Path(path), reader.meta, data, reader.columns)
