"""Where the stream goes: files, viewers that cannot be reached or started, `hg guide --rerun`."""

from __future__ import annotations

import json
import logging
import socket
from collections.abc import Iterator
from pathlib import Path

import numpy as np
import pytest
from viz_rrd import check_matches_recording, entities

from hgcli.cli.main import main
from hgcli.recording import read_recording
from hgcli.viz import scene, stream
from hgcli.viz.options import RerunMode, RerunOptions
from hgcli.viz.stream import VizError, open_stream, plan_stream


@pytest.fixture
def closed_port() -> Iterator[int]:
    """A local port bound but not listening: connecting is refused, and no one else takes it."""
    sock = socket.socket(socket.AF_INET, socket.SOCK_STREAM)
    sock.bind(("127.0.0.1", 0))
    yield sock.getsockname()[1]
    sock.close()


def test_off_opens_nothing(tmp_path: Path) -> None:
    assert plan_stream(RerunOptions(RerunMode.OFF), tmp_path) is None
    assert not list(tmp_path.iterdir())


def test_auto_without_display_saves_in_the_run_folder(tmp_path: Path,
                                                      monkeypatch: pytest.MonkeyPatch) -> None:
    monkeypatch.delenv("DISPLAY", raising=False)
    monkeypatch.delenv("WAYLAND_DISPLAY", raising=False)
    plan = plan_stream(RerunOptions(), tmp_path)
    assert plan is not None and plan.mode is RerunMode.SAVE
    assert plan.file == tmp_path / "rerun.rrd" and plan.viewer_url is None
    assert plan.describe() == f"file {tmp_path / 'rerun.rrd'}"


def test_unreachable_viewer_warns_and_saves(tmp_path: Path, closed_port: int,
                                            caplog: pytest.LogCaptureFixture) -> None:
    opts = RerunOptions.from_cli("connect", None, f"127.0.0.1:{closed_port}")
    with caplog.at_level(logging.WARNING, logger="hgcli.viz.stream"):
        viz = open_stream(opts, tmp_path, "test")
    assert viz is not None
    assert viz.plan.mode is RerunMode.SAVE and viz.file == tmp_path / "rerun.rrd"
    assert len(viz.warnings) == 1 and "not reachable" in viz.warnings[0]
    assert f"127.0.0.1:{closed_port}" in caplog.text and "saving" in caplog.text
    import rerun as rr

    viz.rec.log("probe", rr.Points3D([[1.0, 2.0, 3.0]]), static=True)
    viz.close()
    assert "probe" in entities(viz.file)


def test_spawn_without_a_viewer_program_warns_and_saves(tmp_path: Path,
                                                        monkeypatch: pytest.MonkeyPatch) -> None:
    monkeypatch.setattr(stream, "_viewer_executable", lambda: None)
    monkeypatch.setattr(stream, "reachable", lambda endpoint, timeout=1.0: "refused")
    monkeypatch.setenv("DISPLAY", ":0")
    plan = plan_stream(RerunOptions(), tmp_path)  # auto with a display: spawn
    assert plan is not None and plan.mode is RerunMode.SAVE and plan.file is not None
    assert "no 'rerun' executable" in plan.warnings[0]


def test_reachable_viewer_is_streamed_to_and_a_given_file_kept(tmp_path: Path) -> None:
    with socket.socket() as server:
        server.bind(("127.0.0.1", 0))
        server.listen()
        port = server.getsockname()[1]
        opts = RerunOptions.from_cli("connect", tmp_path / "copy.rrd", f"127.0.0.1:{port}")
        plan = plan_stream(opts, tmp_path)
    assert plan is not None and plan.mode is RerunMode.CONNECT and not plan.warnings
    assert plan.viewer_url == f"rerun+http://127.0.0.1:{port}/proxy"
    assert plan.file == tmp_path / "copy.rrd"
    assert plan.describe() == f"viewer {plan.viewer_url}, file {plan.file}"


def test_unwritable_file_is_one_line(tmp_path: Path) -> None:
    blocker = tmp_path / "file"
    blocker.write_text("")
    with pytest.raises(VizError, match=r"^--rerun-file: cannot write .*x\.rrd"):
        plan_stream(RerunOptions(RerunMode.SAVE, blocker / "x.rrd"), tmp_path)


def test_guide_with_an_unreachable_viewer_goes_on_saving(
        tmp_path: Path, closed_port: int, capsys: pytest.CaptureFixture[str],
        caplog: pytest.LogCaptureFixture) -> None:
    """Bad input: the run goes on, the stream is saved by the logging process, nothing lost."""
    with caplog.at_level(logging.WARNING):
        code = main(["guide", "--duration", "0.3", "--rerun", "connect",
                     "--rerun-url", f"127.0.0.1:{closed_port}", "--out", str(tmp_path)])
    out = capsys.readouterr().out
    assert code == 0
    assert "not reachable" in caplog.text
    rrd = tmp_path / "rerun.rrd"
    assert f"rerun: file {rrd}" in out
    summary = json.loads((tmp_path / "summary.json").read_text())
    rec = read_recording(tmp_path / "recording.csv")
    assert summary["rerun"]["mode"] == "save" and summary["rerun"]["rows"] == len(rec)
    assert "not reachable" in summary["rerun"]["warnings"][0]
    check_matches_recording(rrd, rec)
    assert scene.body_path("link3") in entities(rrd)


def test_guide_rerun_off_writes_no_rrd(tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    assert main(["guide", "--duration", "0.05", "--rerun", "off", "--out", str(tmp_path)]) == 0
    assert "rerun:" not in capsys.readouterr().out
    assert not (tmp_path / "rerun.rrd").exists()


def test_guide_bad_rerun_url_is_one_line(tmp_path: Path,
                                         capsys: pytest.CaptureFixture[str]) -> None:
    code = main(["guide", "--rerun-url", "http://viewer:9876", "--out", str(tmp_path / "run")])
    err = capsys.readouterr().err
    assert code == 2
    assert err.startswith("hg: error: --rerun-url: scheme 'http'") and err.count("\n") == 1


def test_logging_failure_is_a_warning_and_the_run_goes_on(tmp_path: Path, tool,
                                                          monkeypatch: pytest.MonkeyPatch) -> None:
    from hgcli import session
    from hgcli.cli import common
    from hgcli.guiding import GuideRequest, run_guide
    from hgcli.viz.columns import RowLogger
    from hgcli.viz.sink import open_sink

    sink = open_sink(RerunOptions(RerunMode.SAVE), tmp_path, tool, where="inline",
                     batch_ticks=20)
    assert sink is not None

    def broken(self, rows):  # noqa: ANN001, ANN202 - stands in for RowLogger.log
        raise RuntimeError("viewer gone")

    monkeypatch.setattr(RowLogger, "log", broken)
    req = GuideRequest(robot="sim", wrench="ft", tool=tool,
                       guide=session.load_guide_config(common.default_guide_config("ft")),
                       out=tmp_path, duration=0.1, extra_sinks=[sink])
    summary = run_guide(req)
    assert summary["ok"] and summary["ticks"] > 90
    assert sink.summary()["warnings"] == ["rerun logging stopped: RuntimeError: viewer gone"]
    assert len(read_recording(tmp_path / "recording.csv")) == summary["ticks"]


@pytest.mark.slow
def test_killed_run_keeps_a_readable_rrd(tmp_path: Path) -> None:
    """SIGKILL of `hg guide`: the logging process closes the .rrd with what it had."""
    import signal
    import subprocess
    import sys
    import time
    import warnings

    from rerun_bindings import check_for_rrd_footer

    proc = subprocess.Popen([sys.executable, "-m", "hgcli.cli.main", "guide", "--rerun", "save",
                             "--out", str(tmp_path)], stdout=subprocess.DEVNULL,
                            stderr=subprocess.DEVNULL)
    csv, rrd = tmp_path / "recording.csv", tmp_path / "rerun.rrd"
    deadline = time.monotonic() + 60
    while time.monotonic() < deadline and proc.poll() is None:
        if csv.exists() and csv.stat().st_size > 1_000_000:  # some 1000 ticks recorded
            break
        time.sleep(0.05)
    assert proc.poll() is None, "the run ended before it could be killed"
    proc.send_signal(signal.SIGKILL)
    proc.wait()
    deadline = time.monotonic() + 30
    while time.monotonic() < deadline and not check_for_rrd_footer(str(rrd)):
        time.sleep(0.2)
    assert check_for_rrd_footer(str(rrd))
    with warnings.catch_warnings():  # the last row may be cut, or not
        warnings.simplefilter("ignore")
        rec = read_recording(csv)
    from viz_rrd import scalars

    logged = scalars(rrd, scene.WRENCH_MEASURED)
    assert len(logged) >= 500
    raw = rec.block("raw_", ["fx", "fy", "fz", "tx", "ty", "tz"])
    # Both are the run's first ticks. The recording writes whole blocks of 250 rows, so a kill
    # loses up to one block of it; the viewer's stream goes tick by tick and may be ahead.
    assert len(logged) - len(raw) < 250
    n = min(len(logged), len(raw))
    np.testing.assert_array_equal(logged[:n], raw[:n])


def _chunks(rrd: Path, entity: str) -> tuple[int, list[float]]:
    from rerun.chunk import RrdReader

    count, values = 0, []
    for chunk in RrdReader(rrd).stream():
        if chunk.entity_path.lstrip("/") == entity and not chunk.is_static:
            count += 1
            batch = chunk.to_record_batch()
            col = next(n for n in batch.schema.names if n.endswith("scalars"))
            values.extend(v[0] for v in batch.column(col).to_pylist())
    return count, sorted(values)


@pytest.mark.parametrize("compacted", [True, False])
def test_the_saved_file_is_compacted_when_the_stream_closes(
        tmp_path: Path, monkeypatch: pytest.MonkeyPatch, compacted: bool) -> None:
    """Logged and flushed one row at a time (as a live run sends), the file holds a chunk per
    row; closed, it holds a few, with every value (the negative control: COMPACT off)."""
    import rerun as rr

    monkeypatch.setattr(stream, "COMPACT", compacted)
    viz = open_stream(RerunOptions(RerunMode.SAVE), tmp_path)
    assert viz is not None
    for k in range(200):
        viz.rec.set_time("tick", sequence=k)
        viz.rec.log("signal", rr.Scalars([float(k)]))
        if k % 10 == 0:
            viz.rec.flush()
    viz.close()
    count, values = _chunks(tmp_path / "rerun.rrd", "signal")
    assert values == [float(k) for k in range(200)]
    assert not viz.warnings
    if compacted:
        assert count <= 2
    else:
        assert count >= 10
