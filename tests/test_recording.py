"""The recording format: round trip, truncation, foreign files."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest

from hgcli.errors import RecordingError
from hgcli.recording import COLUMNS, RecordingWriter, read_recording


def test_round_trip_exact(tmp_path: Path) -> None:
    rows = np.random.default_rng(0).normal(size=(600, len(COLUMNS)))
    with RecordingWriter(tmp_path / "r.csv", {"tool": "x"}, block=128) as w:
        for row in rows:
            w.write(row)
    rec = read_recording(tmp_path / "r.csv")
    assert rec.meta == {"tool": "x"}
    np.testing.assert_array_equal(rec.data, rows)  # 17 significant digits: exact
    np.testing.assert_array_equal(rec["t"], rows[:, 0])


def test_truncated_last_row_is_dropped_with_a_warning(tmp_path: Path) -> None:
    rows = np.ones((10, len(COLUMNS)))
    with RecordingWriter(tmp_path / "r.csv", {}) as w:
        for row in rows:
            w.write(row)
    text = (tmp_path / "r.csv").read_text()
    (tmp_path / "r.csv").write_text(text[:-25])
    with pytest.warns(UserWarning, match="truncated recording"):
        rec = read_recording(tmp_path / "r.csv")
    assert len(rec) == 9


def test_foreign_and_missing_files(tmp_path: Path) -> None:
    (tmp_path / "f.csv").write_text("a,b\n1,2\n")
    with pytest.raises(RecordingError, match="not an hgcli recording"):
        read_recording(tmp_path / "f.csv")
    with pytest.raises(RecordingError, match="no such recording"):
        read_recording(tmp_path / "none.csv")
    (tmp_path / "v.csv").write_text("# hgcli-recording v9 {}\nt\n")
    with pytest.raises(RecordingError, match="format 'v9'"):
        read_recording(tmp_path / "v.csv")
