"""Beyond the paper: locked axes, group selection, locks, limits, singularities, watchdogs."""

from __future__ import annotations

import os
import signal
import subprocess
import sys
import time
from pathlib import Path

import numpy as np
import pytest
from sim_runs import guide, max_abs_deviation_mm, max_rotation_deg

from hgcli.recording import read_recording
from hgcli.robot_model import read_limits

ROOT = Path(__file__).resolve().parent.parent


def test_paper_mode_obeys_the_equations(tmp_path: Path) -> None:
    """With every extension off, the commanded twist is eq. (18) of the hand force, eq. (4)."""
    paper = {
        "hold": {"gain_linear": 0.0, "gain_angular": 0.0, "deflection_feedforward": False},
        "hysteresis": 0.0,
        "switch_dwell_s": 0.0,
        "redundancy": {"gain": 0.0},
        "limits": {
            "max_linear_acceleration": 1e9,
            "max_angular_acceleration": 1e9,
            "max_tcp_speed": 1.0,
            "sigma_slow": 0.0,
        },
    }
    summary, rec = guide(tmp_path, guide_overrides=paper)
    f = rec.block("hand_base_", ["fx", "fy", "fz"])
    v = rec.block("", ["vx", "vy", "vz"])
    tr = rec.meta["guide"]["translation"]
    for k in range(0, len(rec), 7):
        axis = int(np.argmax(np.abs(f[k])))
        mags = np.sort(np.abs(f[k]))
        if mags[2] == mags[1]:
            continue
        excess = abs(f[k, axis]) - tr["threshold"]
        expected = np.zeros(3)
        if excess > 0:
            expected[axis] = np.sign(f[k, axis]) * excess / tr["damping"]
        np.testing.assert_allclose(v[k], expected, atol=1e-12)
    # The open loop of the paper on an elastic arm: the deviation is larger than with hold.
    assert max_abs_deviation_mm(rec)[0] > 0.02


def test_back_and_forth_locked_axes_return(tmp_path: Path) -> None:
    """Shortened version of the 10-minute drift test (benchmarks/ runs the full 10 minutes)."""
    from hg_sim.operator import Scenario

    from hgcli.config import load

    scenario = load(Scenario, ROOT / "configs" / "scenarios" / "back-and-forth.toml")
    short = tmp_path / "bf.toml"
    import tomli_w

    data = scenario.model_dump(exclude_none=True)
    data["repeat"] = 3
    short.write_text(tomli_w.dumps(data))
    _, rec = guide(tmp_path, scenario=str(short))
    p = rec.tcp_position
    assert np.ptp(p[:, 1]) > 0.14  # it did move 150 mm back and forth
    drift = np.abs(p[-1] - p[0]) * 1e3
    assert drift[0] < 0.01 and drift[2] < 0.01, drift
    assert max_abs_deviation_mm(rec)[[0, 2]].max() < 0.03
    assert max_rotation_deg(rec) < 0.01


def test_diagonal_push_does_not_chatter(tmp_path: Path) -> None:
    latched, rec = guide(tmp_path / "a", scenario="diagonal")
    raw, _ = guide(
        tmp_path / "b",
        scenario="diagonal",
        guide_overrides={"hysteresis": 0.0, "switch_dwell_s": 0.0},
    )
    assert latched["group_switches"] <= 2
    assert raw["group_switches"] > 5 * max(1, latched["group_switches"])
    assert max_abs_deviation_mm(rec).min() < 0.05  # one axis moved, the other stayed


def test_exclusive_mode_runs_paper_scenario(tmp_path: Path) -> None:
    summary, rec = guide(tmp_path, guide_overrides={"mode": "exclusive"})
    assert abs(rec.tcp_position[-1, 1] - rec.tcp_position[0, 1]) > 0.24
    assert max_abs_deviation_mm(rec)[[0, 2]].max() < 0.09


def test_user_axis_lock_keeps_only_x(tmp_path: Path) -> None:
    summary, rec = guide(tmp_path, scenario="diagonal", guide_overrides={"axes": {"free": ["x"]}})
    d = max_abs_deviation_mm(rec)
    assert d[0] > 20.0 and d[1] < 0.15 and d[2] < 0.15, d  # measured y 0.081, z 0.021 mm


def test_user_frame_lock(tmp_path: Path) -> None:
    # A user frame turned 45 deg about z: its x axis is the diagonal; only it may move.
    summary, rec = guide(
        tmp_path,
        scenario="diagonal",
        guide_overrides={
            "mode": "free",
            "axes": {"frame": "user", "free": ["x"], "user_rpy_deg": [0, 0, 45]},
        },
    )
    d = rec.tcp_position[-1] - rec.tcp_position[0]
    assert np.linalg.norm(d) > 0.02
    off = abs(np.dot(d, [-np.sqrt(0.5), np.sqrt(0.5), 0.0]))
    assert off < 1e-4, off


def test_joint_limit_is_never_crossed(tmp_path: Path) -> None:
    summary, rec = guide(tmp_path, scenario="joint-limit")
    lim = read_limits()
    q = rec.block("q_meas_", [str(i) for i in range(1, 8)])
    margin = np.minimum(q - lim.q_min, lim.q_max - q).min()
    assert summary["closest_joint_limit_joint"] == "A1"
    assert np.degrees(margin) > 1.9  # the hard margin is 2 deg
    # The haptic cue: the TCP slowed down as A1 approached the limit.
    speed = np.linalg.norm(rec.block("", ["vx", "vy", "vz"]), axis=1)
    assert speed.max() > 0.05 and speed[-600:].max() < 0.01


@pytest.mark.parametrize("scenario", ["reach", "wrist"])
def test_singularities_keep_joint_speeds_within_limits(tmp_path: Path, scenario: str) -> None:
    summary, rec = guide(tmp_path, scenario=scenario)
    assert summary["peak_joint_speed_ratio"] <= 1.0 + 1e-9
    if scenario == "reach":
        assert summary["min_sigma"] < 0.08  # it went close to the stretched-arm singularity
        assert max_abs_deviation_mm(rec)[[1, 2]].max() < 0.5


def test_collision_threshold_holds_and_stops(tmp_path: Path) -> None:
    summary, rec = guide(tmp_path, guide_overrides={"watchdog": {"max_hand_force": 10.0}})
    assert not summary["ok"] and summary["reason"].startswith("collision: hand force")
    assert np.abs(rec["hand_base_fy"]).max() <= 10.0


def test_stale_wrench_holds_and_stops(tmp_path: Path) -> None:
    # 50 ms between samples. The watchdog of the run itself (the check of the tool at rest
    # before it would refuse to start: below).
    summary, rec = guide(tmp_path, wrench_options={"rate_hz": 20.0}, tool_check=False)
    assert not summary["ok"] and "newest sample is" in summary["reason"]
    assert rec.time[-1] < 0.06


def test_stale_wrench_before_the_start_refuses_it(tmp_path: Path) -> None:
    from hgcli.errors import HgError

    with pytest.raises(HgError, match="newest sample is"):
        guide(tmp_path, wrench_options={"rate_hz": 20.0})


@pytest.mark.slow
def test_sigterm_holds_and_keeps_a_readable_recording(tmp_path: Path) -> None:
    proc = subprocess.Popen(
        [
            sys.executable,
            "-m",
            "hgcli.cli.main",
            "guide",
            "--out",
            str(tmp_path),
            "--operator",
            "hands-off",
        ],
        cwd=ROOT,
        stdout=subprocess.PIPE,
        stderr=subprocess.PIPE,
        text=True,
        env={**os.environ, "PYTHONUNBUFFERED": "1"},
    )
    # Guiding, not starting: the recording has rows (its first block, 250 ticks, is written).
    deadline = time.monotonic() + 300
    path = tmp_path / "recording.csv"
    while time.monotonic() < deadline and not (
        path.exists() and path.read_text(encoding="utf-8").count("\n") > 100
    ):
        time.sleep(0.2)
    time.sleep(1.0)
    proc.send_signal(signal.SIGTERM)
    out, err = proc.communicate(timeout=120)
    assert proc.returncode == 130, err  # interrupted, after the hold and the flush
    assert "terminated (SIGTERM)" in out
    rec = read_recording(tmp_path / "recording.csv")
    assert len(rec) > 100
