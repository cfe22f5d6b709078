"""A Ctrl-C or SIGTERM that lands in the recording's block write (deferred to its end, so
raised inside the tick that the block completes): the summary counts the rows the recording
holds. Before, that tick was in the recording but not counted (2500 rows, ``ticks`` 2499),
found by ``benchmarks/attack.py --kills``."""

from __future__ import annotations

import json
import signal

import pytest
from sim_runs import guide

from hgcli import recording


@pytest.mark.parametrize("sig", [signal.SIGINT, signal.SIGTERM])
def test_a_signal_during_a_block_write_is_counted_with_the_rows(tmp_path, monkeypatch, sig) -> None:  # noqa: ANN001
    writes = {"n": 0}
    real_write = recording._write

    def write(fd: int, data: memoryview) -> int:
        writes["n"] += 1
        if writes["n"] == 3:  # the header, the first block, then this one: mid-run
            signal.raise_signal(sig)  # deferred until the block is written
        return real_write(fd, data)

    monkeypatch.setattr(recording, "_write", write)
    summary, rec = guide(tmp_path, scenario="back-and-forth", duration=5.0, tool_check=False)
    assert summary["interrupted"]
    assert len(rec) == 500  # two blocks of 250 rows, the second whole
    assert summary["ticks"] == len(rec)
    assert json.loads((tmp_path / "summary.json").read_text())["ticks"] == len(rec)
