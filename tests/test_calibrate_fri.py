"""`hg calibrate --robot iiwa` against `hg fri-sim` (two processes, real sockets), at the 5 ms
and the 1 ms send period (slow: each calibration is about a minute of wall time).

The simulated controller's robot carries ``tests/data/tool_medium.toml`` (1.6 kg, centre of
mass 10 cm off the axis); `hg calibrate` starts from a guess (1 kg on the axis) with the same
sensor and TCP frames, reads the joint torques (``--wrench joint-torque``) and must find the
tool. The controller counts every commanding cycle it sent and never got an answer for: there
must be none, at either period, while the poses are planned, while the robot moves and while
the session ends. On this loaded 2-core machine part of the answers are late (at 1 ms the
control step takes about as long as the period; at 5 ms, when other jobs load both cores): the
controller only measures (``abort_on_quality = false``), and the late answers are printed,
not asserted (docs/calibration.md has the measured figures).
"""

from __future__ import annotations

import json
import os
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest
from fri_link import free_udp_port

from hgcli import session

pytestmark = pytest.mark.slow

DATA = Path(__file__).resolve().parent / "data"
HG = [sys.executable, "-m", "hgcli.cli.main"]
TRUE_TOOL = DATA / "tool_medium.toml"

GUESS = """\
name = "guess"
mass = 1.0
com = [0.0, 0.0, 0.05]
grip = [0.0, 0.0, 0.07]

[sensor]
position = [0.0, 0.0, 0.015]
rpy_deg = [0.0, 0.0, -90.0]

[tcp]
position = [0.0, 0.05, 0.15]
rpy_deg = [0.0, 0.0, 0.0]
"""


def _controller_config(path: Path, send_period_ms: int) -> Path:
    lines = [
        f"send_period_ms = {send_period_ms}",
        "overlay_start_s = 0.05",
        "close_after_s = 0.2",
        "client_timeout_s = 30",
        "abort_on_quality = false",
    ]
    path.write_text("\n".join(lines) + "\n", encoding="utf-8")
    return path


def calibrate_through_fri(
    tmp_path: Path, send_period_ms: int, extra: tuple[str, ...] = ()
) -> tuple[int, str, dict, dict | None]:
    """Run `hg fri-sim` and `hg calibrate --robot iiwa` against it; their exit code of
    calibrate, its stderr, the controller's statistics and calibrate's report (or None)."""
    client_port, controller_port = free_udp_port(), free_udp_port()
    (tmp_path / "guess.toml").write_text(GUESS, encoding="utf-8")
    (tmp_path / "backend.toml").write_text('profile = "ideal"\n', encoding="utf-8")
    stats = tmp_path / "stats.json"
    env = {**os.environ, "PYTHONUNBUFFERED": "1"}
    controller = subprocess.Popen(
        [
            *HG,
            "fri-sim",
            "--config",
            str(_controller_config(tmp_path / "sim.toml", send_period_ms)),
            "--port",
            str(controller_port),
            "--client-port",
            str(client_port),
            "--operator",
            "none",
            "--tool",
            str(TRUE_TOOL),
            "--sim-config",
            str(tmp_path / "backend.toml"),
            "--stats-json",
            str(stats),
        ],
        stdout=subprocess.PIPE,
        stderr=subprocess.STDOUT,
        text=True,
        env=env,
    )
    try:
        client = subprocess.run(
            [
                *HG,
                "calibrate",
                "--robot",
                "iiwa",
                "--wrench",
                "joint-torque",
                "--tool",
                str(tmp_path / "guess.toml"),
                "--out",
                str(tmp_path / "run"),
                "--rerun",
                "off",
                "-R",
                f"controller_port={controller_port}",
                "-R",
                f"client_port={client_port}",
                "-R",
                "client_host=127.0.0.1",
                "-R",
                "receive_timeout_s=0.5",
                *extra,
            ],
            capture_output=True,
            text=True,
            env=env,
            timeout=600,
        )
        log, _ = controller.communicate(timeout=60)
    finally:
        if controller.poll() is None:
            controller.kill()
            controller.wait()
    print(log)
    report_file = tmp_path / "run" / "report.json"
    report = json.loads(report_file.read_text()) if report_file.exists() else None
    return client.returncode, client.stderr, json.loads(stats.read_text()), report


def _errors(report: dict) -> tuple[float, float]:
    true = session.load_tool(str(TRUE_TOOL))
    est = report["estimate"]
    return (
        abs(est["mass_kg"] - true.mass),
        float(np.linalg.norm(np.subtract(est["com_m"], true.com))),
    )


@pytest.mark.parametrize("period_ms", [5, 1])
def test_calibration_through_fri_finds_the_tool_and_leaves_no_cycle_unanswered(
    tmp_path: Path, period_ms: int
) -> None:
    code, err, stats, report = calibrate_through_fri(tmp_path, period_ms)
    assert code == 0, err
    assert report is not None
    dm, dc = _errors(report)
    robot = report["status"]["robot"]
    print(
        f"{period_ms} ms: mass error {dm * 1e3:.2f} g, CoM error {dc * 1e3:.3f} mm; client: "
        f"{robot['late_answers']} late answers ({100 * robot['late_fraction']:.2f} %); "
        f"controller: {stats['late']} late, {stats['missed_cycles']} missed cycles, "
        f"{stats['unanswered_commanding']} commanding cycles unanswered"
    )
    assert stats["unanswered_commanding"] == 0
    assert stats["rejected"] is None
    assert dm < 2e-3
    assert dc < 0.3e-3
