"""Teach: waypoints recorded by scenario events, dwell and keys; safe appends; reading back."""

from __future__ import annotations

import io
import signal
import subprocess
import sys
import time
from pathlib import Path

import numpy as np
import pytest

from hgcli import session
from hgcli.cli.common import default_guide_config, default_scenario
from hgcli.cli.main import main
from hgcli.evaluate.nominal import load_nominal
from hgcli.guiding import GuideRequest, run_guide
from hgcli.recording import read_recording
from hgcli.teach import DwellTrigger, KeyTrigger

ROOT = Path(__file__).resolve().parent.parent


def teach_run(
    out: Path,
    scenario: str,
    dwell: float | None = None,
    stream: str | None = None,
    duration: float | None = None,
):
    req = GuideRequest(
        robot="sim",
        wrench="ft",
        tool=session.load_tool("default"),
        guide=session.load_guide_config(default_guide_config("ft")),
        scenario=default_scenario("sim", scenario),
        out=out,
        waypoints=out / "waypoints.toml",
        robot_options={"profile": "ideal"},
        dwell=dwell,
        duration=duration,
    )
    if stream is not None:
        from hgcli import teach

        original = teach.KeyTrigger
        teach.KeyTrigger = lambda: original(io.StringIO(stream))  # type: ignore[misc]
        req.keys = True
        try:
            summary = run_guide(req)
        finally:
            teach.KeyTrigger = original  # type: ignore[misc]
    else:
        summary = run_guide(req)
    return summary, read_recording(out / "recording.csv"), load_nominal(out / "waypoints.toml")


def assert_matches_recording(rec, out: Path) -> None:
    import tomllib

    data = tomllib.loads((out / "waypoints.toml").read_text())
    for wp in data["waypoints"]:
        k = int(np.argmin(np.abs(rec.time - wp["time"])))
        assert rec.time[k] == wp["time"]
        np.testing.assert_allclose(wp["position"], rec.tcp_position[k], rtol=0, atol=1e-9)
        np.testing.assert_allclose(wp["quaternion"], rec.tcp_quaternion[k], rtol=0, atol=1e-9)
        np.testing.assert_allclose(
            wp["joints"], rec.block("q_meas_", list("1234567"))[k], rtol=0, atol=1e-9
        )


def test_scenario_events_record_poses(tmp_path: Path) -> None:
    summary, rec, nominal = teach_run(tmp_path, "teach")
    assert summary["waypoints"] == ["wp1", "wp2", "wp3"]
    assert nominal.kind == "waypoints" and len(nominal.waypoint_names) == 3
    assert_matches_recording(rec, tmp_path)
    import tomllib

    groups = [
        w["group"] for w in tomllib.loads((tmp_path / "waypoints.toml").read_text())["waypoints"]
    ]
    assert groups == ["y", "z", "tilt"]


def test_dwell_records_once_per_rest(tmp_path: Path) -> None:
    summary, rec, _ = teach_run(tmp_path, "paper", dwell=0.5)
    assert summary["waypoints"] == ["wp1"]  # after the push; the settle before it does not count
    assert_matches_recording(rec, tmp_path)


def test_keys_record(tmp_path: Path) -> None:
    summary, rec, _ = teach_run(tmp_path, "hands-off", stream="\n \n", duration=1.0)
    assert summary["waypoints"] == ["wp1", "wp2", "wp3"]
    assert_matches_recording(rec, tmp_path)


def test_dwell_trigger_pure() -> None:
    d = DwellTrigger(dwell=0.1)
    fired = [d.update(0.001 * k, np.array([min(k, 100) * 1e-4, 0, 0])) for k in range(400)]
    assert sum(fired) == 1 and 0.19 < 0.001 * fired.index(True) < 0.25


def test_key_trigger_reads_lines() -> None:
    keys = KeyTrigger(io.StringIO("\n\nx \n")).start()
    keys._thread.join(10.0)  # the reader ends at the end of the stream
    assert not keys._thread.is_alive()
    assert [keys.pending() for _ in range(5)] == [1, 1, 1, 1, 0]
    keys.close()


@pytest.mark.slow
def test_killed_run_keeps_its_waypoints(tmp_path: Path) -> None:
    proc = subprocess.Popen(
        [
            sys.executable,
            "-m",
            "hgcli.cli.main",
            "guide",
            "--operator",
            "teach",
            "--out",
            str(tmp_path),
            "--no-keys",
            "--rerun",
            "off",
        ],
        cwd=ROOT,
        stdout=subprocess.DEVNULL,
        stderr=subprocess.DEVNULL,
    )
    path = tmp_path / "waypoints.toml"
    deadline = time.monotonic() + 300
    while time.monotonic() < deadline:
        if path.exists() and path.read_text().count("[[waypoints]]") >= 2:
            break
        time.sleep(0.05)
    proc.send_signal(signal.SIGKILL)
    proc.wait(timeout=30)
    nominal = load_nominal(path)
    assert len(nominal.waypoint_names) >= 2


def test_bad_waypoint_files_one_line(tmp_path: Path, capsys) -> None:
    rec_dir = tmp_path / "run"
    teach_run(rec_dir, "teach")
    corrupt = tmp_path / "corrupt.toml"
    corrupt.write_text('format_version = 1\nkind = "waypoints"\n[[waypoints]]\nname = 3 3\n')
    newer = tmp_path / "newer.toml"
    newer.write_text(
        (rec_dir / "waypoints.toml")
        .read_text()
        .replace("format_version = 1", "format_version = 99")
    )
    for bad in (corrupt, newer):
        code = main(
            ["evaluate", "path-error", str(rec_dir / "recording.csv"), "--nominal", str(bad)]
        )
        err = capsys.readouterr().err
        assert code == 2
        lines = [line for line in err.splitlines() if line.strip()]
        assert len(lines) == 1 and "Traceback" not in err, err
    assert (
        main(
            [
                "evaluate",
                "path-error",
                str(rec_dir / "recording.csv"),
                "--nominal",
                str(rec_dir / "waypoints.toml"),
            ]
        )
        == 0
    )
