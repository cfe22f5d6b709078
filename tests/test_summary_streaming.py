"""The end-of-run summary streams over the recording: the same numbers as over the whole
recording in memory, in a memory that does not grow with the file's text."""

from __future__ import annotations

import tracemalloc
import warnings
from pathlib import Path
from typing import Any

import numpy as np
import pytest

from hgcli import loop, session
from hgcli.core import pathstats
from hgcli.errors import RecordingError
from hgcli.guiding import summarize_run
from hgcli.recording import (
    COLUMNS,
    TRUE_TCP_COLUMNS,
    RecordingReader,
    RecordingWriter,
    columns,
    read_recording,
)
from hgcli.robot_model import read_limits

RATE = 1000.0
OUTCOME = loop.RunOutcome(reason="scenario complete", ok=True, ticks=0)


def _whole(path: Path, params: Any) -> dict[str, Any]:
    """The summary's numbers as the summary computed them before it streamed: the whole
    recording in memory, then :func:`pathstats.summarize` and :func:`pathstats.motion_stats`
    over whole arrays (an all-``nan`` maximum is ``nan``, with numpy's warning)."""
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", RuntimeWarning)
        return _whole_arrays(read_recording(path), params)


def _whole_arrays(rec: Any, params: Any) -> dict[str, Any]:
    ps = pathstats.summarize(rec.time, rec.tcp_position, rec.tcp_quaternion)
    p_true, q_true = rec.true_tcp_position, rec.true_tcp_quaternion
    true_ps = (
        None
        if p_true is None or q_true is None
        else pathstats.summarize(rec.time, p_true, q_true, main_axis=ps.main_axis)
    )
    ms = pathstats.motion_stats(
        rec.time,
        rec.q_commanded,
        rec.block("", ["vx", "vy", "vz", "wx", "wy", "wz"]),
        rec["axis"],
        rec["rotation"],
        rec["sigma_min"],
        params.ik.q_min,
        params.ik.q_max,
        params.ik.qdot_max,
    )
    compute = rec["tick_compute"] if len(rec) else np.zeros(1)
    return {
        "path": ps,
        "true": true_ps,
        "motion": ms,
        "joint": rec.joint_names[ms.closest_limit_joint],
        "median": float(np.median(compute)),
        "p99": float(np.percentile(compute, 99)),
    }


def _expected(whole: dict[str, Any]) -> dict[str, Any]:
    """The summary entries that ``whole`` gives (as :func:`summarize_run` writes them)."""
    ps, true_ps, ms = whole["path"], whole["true"], whole["motion"]

    def cross(s: pathstats.PathSummary) -> dict[str, float]:
        return {
            "xyz"[i]: float(s.max_cross_deviation[i] * 1e3) for i in range(3) if i != ps.main_axis
        }

    return {
        "duration_s": ps.duration,
        "path_length_mm": ps.path_length * 1e3,
        "displacement_mm": (ps.displacement * 1e3).tolist(),
        "main_axis": "xyz"[ps.main_axis],
        "truth": true_ps is not None,
        "max_cross_deviation_mm": cross(ps),
        "max_rotation_deg": float(np.degrees(ps.max_rotation)),
        "true_max_cross_deviation_mm": None if true_ps is None else cross(true_ps),
        "true_max_rotation_deg": None
        if true_ps is None
        else float(np.degrees(true_ps.max_rotation)),
        "tick_compute_median_us": whole["median"] * 1e6,
        "tick_compute_p99_us": whole["p99"] * 1e6,
        "group_switches": ms.group_switches,
        "peak_linear_acceleration": ms.peak_linear_acceleration,
        "peak_angular_acceleration": ms.peak_angular_acceleration,
        "peak_joint_speed_ratio": ms.peak_joint_speed_ratio,
        "closest_joint_limit_deg": float(np.degrees(ms.closest_limit)),
        "closest_joint_limit_joint": whole["joint"],
        "min_sigma": ms.min_sigma,
    }


def _random_run(n: int, seed: int, truth: str = "finite") -> np.ndarray:
    """``n`` rows of :func:`columns` (7 joints) with a wandering TCP, random groups, repeated
    times (a zero dt), ``nan`` twists, and the true pose ``finite``, ``nan`` in one row, or
    ``nan`` everywhere (a real robot)."""
    rng = np.random.default_rng(seed)
    cols = columns(7)
    data = rng.normal(size=(n, len(cols)))
    ix = {c: i for i, c in enumerate(cols)}
    t = np.cumsum(rng.choice([0.0, 1e-3, 1e-3, 2e-3], size=n))
    data[:, ix["t"]] = t
    data[:, ix["tick_compute"]] = rng.uniform(1e-4, 2e-3, size=n)
    p = np.cumsum(rng.normal(scale=1e-4, size=(n, 3)), axis=0) + [0.5, 0.0, 0.4]
    p[:, 1] += np.linspace(0.0, 0.25, n)
    for k, c in enumerate("xyz"):
        data[:, ix[f"tcp_{c}"]] = p[:, k]
        data[:, ix[f"true_tcp_{c}"]] = p[:, k] + rng.normal(scale=2e-5, size=n)
    for prefix in ("tcp_", "true_tcp_"):
        q = rng.normal(size=(n, 4)) * [1.0, 0.05, 0.05, 0.05] + [3.0, 0.0, 0.0, 0.0]
        q /= np.linalg.norm(q, axis=1, keepdims=True)
        for k, c in enumerate(("qw", "qx", "qy", "qz")):
            data[:, ix[f"{prefix}{c}"]] = q[:, k]
    data[:, ix["axis"]] = rng.choice([-1.0, 0.0, 1.0, 2.0], size=n)
    data[:, ix["rotation"]] = rng.choice([0.0, 0.0, 1.0, 2.0], size=n)
    twist = [ix[c] for c in ("vx", "vy", "vz", "wx", "wy", "wz")]
    data[:, twist] *= 5e-3
    data[rng.integers(0, n, size=5), twist[0]] = np.nan
    for j in range(1, 8):
        data[:, ix[f"q_cmd_{j}"]] = rng.uniform(-2.0, 2.0, size=n)
    data[:, ix["sigma_min"]] = rng.uniform(0.05, 0.3, size=n)
    true = [ix[c] for c in TRUE_TCP_COLUMNS]
    if truth == "nan-row":
        data[n // 2, true[0]] = np.nan
    elif truth == "none":
        data[:, true] = np.nan
    return data


def _write(path: Path, data: np.ndarray, cols: tuple[str, ...]) -> Path:
    meta = {"joints": [f"A{i}" for i in range(1, 8)]}
    with RecordingWriter(path, meta, columns=cols) as w:
        for row in data:
            w.write(row)
    return path


@pytest.fixture
def params(tool, guide_config):  # noqa: ANN001, ANN201
    return session.control_params(guide_config, tool, read_limits())


@pytest.mark.parametrize("truth", ["finite", "nan-row", "none", "no-columns"])
@pytest.mark.parametrize("chunk", [1, 2, 7, 1000, 4096])
def test_streamed_summary_equals_the_whole_recordings(tmp_path, params, truth, chunk) -> None:  # noqa: ANN001
    n = 4321  # 2 rows in a thousand read for the rotation (N // 2000), not a chunk's multiple
    data = _random_run(n, seed=17, truth="finite" if truth == "no-columns" else truth)
    cols = columns(7)
    if truth == "no-columns":
        data, cols = data[:, : len(COLUMNS)], COLUMNS
    path = _write(tmp_path / "recording.csv", data, cols)
    expected = _expected(_whole(path, params))
    summary = summarize_run(path, OUTCOME, RATE, params, chunk_rows=chunk)
    np.testing.assert_equal({k: summary[k] for k in expected}, expected)  # to the last bit
    assert summary["truth"] is (truth == "finite")


@pytest.mark.parametrize("n", [0, 1, 2, 3])
def test_short_recordings_stream_the_same(tmp_path, params, n) -> None:  # noqa: ANN001
    path = _write(tmp_path / "recording.csv", _random_run(max(n, 1), seed=3)[:n], columns(7))
    summary = summarize_run(path, OUTCOME, RATE, params, chunk_rows=2)
    expected = _expected(_whole(path, params))
    np.testing.assert_equal({k: summary[k] for k in expected}, expected)


def test_the_reader_streams_the_rows_read_recording_returns(tmp_path) -> None:  # noqa: ANN001
    data = _random_run(1003, seed=5)
    path = _write(tmp_path / "recording.csv", data, columns(7))
    with path.open("a", encoding="utf-8") as fh:
        fh.write("0.5,1.5")  # a torn last row: dropped with a warning, both ways
    with pytest.warns(UserWarning, match="truncated"):
        whole = read_recording(path).data
    with RecordingReader(path) as reader, pytest.warns(UserWarning, match="truncated"):
        parts = list(reader.chunks(100))
    assert [len(p) for p in parts] == [100] * 10 + [3]
    np.testing.assert_array_equal(np.concatenate(parts), whole)
    np.testing.assert_array_equal(whole, data)


def test_summary_memory_does_not_follow_the_recordings_text(tmp_path, params) -> None:  # noqa: ANN001
    """20 000 rows (20 s at 1 kHz, 24 MB of text): the summary's peak of Python and numpy
    allocations stays under 10 MB (measured: 5.0 MB; before streaming it read the whole
    text and parsed it at once: 189 MB, 9.4 kB a row)."""
    n = 20_000
    path = _write(tmp_path / "recording.csv", _random_run(n, seed=1), columns(7))
    tracemalloc.start()
    try:
        summarize_run(path, OUTCOME, RATE, params)
        _, peak = tracemalloc.get_traced_memory()
    finally:
        tracemalloc.stop()
    assert peak < 10e6, f"{peak / 1e6:.1f} MB"


def test_a_corrupt_row_is_named_by_its_row_in_the_whole_recording(tmp_path) -> None:  # noqa: ANN001
    path = _write(tmp_path / "recording.csv", _random_run(3000, seed=2), columns(7))
    lines = path.read_text(encoding="utf-8").split("\n")
    lines[2500] = "x," + lines[2500].split(",", 1)[1]  # the file's line 2501, body row 2499
    path.write_text("\n".join(lines), encoding="utf-8")
    # numpy counts the body's rows from 0 (the whole body in one parse said the same)
    with pytest.raises(RecordingError, match=r"float64 at row 2498, column 1\.$"):
        read_recording(path)


def test_a_recording_with_a_comment_line_streams_the_same(tmp_path, params) -> None:  # noqa: ANN001
    # a line the parser skips: the second pass cannot count lines as rows, and parses again
    path = _write(tmp_path / "recording.csv", _random_run(4321, seed=9), columns(7))
    lines = path.read_text(encoding="utf-8").split("\n")
    lines.insert(1000, "# a note")
    path.write_text("\n".join(lines), encoding="utf-8")
    summary = summarize_run(path, OUTCOME, RATE, params, chunk_rows=500)
    expected = _expected(_whole(path, params))
    np.testing.assert_equal({k: summary[k] for k in expected}, expected)


def test_metadata_nested_too_deeply_is_one_line(tmp_path) -> None:  # noqa: ANN001
    path = tmp_path / "recording.csv"
    path.write_text("# hgcli-recording v1 " + "[" * 100_000 + "\nt\n1.0\n", encoding="utf-8")
    with pytest.raises(RecordingError, match="corrupt recording metadata") as info:
        read_recording(path)
    assert "\n" not in str(info.value)
