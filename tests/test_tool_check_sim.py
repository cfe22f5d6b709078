"""`hg guide` on the simulator with the wrong tool file: it refuses to start, the override
starts it, the runaway it then is stops within `watchdog.max_unattended_mm`; the right tool
starts every time."""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np
import pytest
from sim_runs import guide

from hgcli.cli.main import main

HEAVY = str(Path(__file__).parent / "data" / "tool_heavy.toml")


def test_wrong_tool_refuses_to_start(tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    out = tmp_path / "run"
    code = main(
        [
            "guide",
            "--operator",
            "hands-off",
            "--duration",
            "1",
            "--rerun",
            "off",
            "--robot-option",
            f"tool={HEAVY}",
            "--out",
            str(out),
        ]
    )
    err = capsys.readouterr().err
    assert code == 2
    assert len(err.strip().splitlines()) == 1, err
    assert "tool check" in err and "hg calibrate" in err and "kg heavier" in err
    assert not out.exists()  # a refused start leaves no run folder


def test_override_starts_and_names_the_tool(
    tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    out = tmp_path / "run"
    code = main(
        [
            "guide",
            "--operator",
            "hands-off",
            "--duration",
            "0.3",
            "--rerun",
            "off",
            "--robot-option",
            f"tool={HEAVY}",
            "--no-tool-check",
            "--out",
            str(out),
        ]
    )
    printed = capsys.readouterr().out
    assert code == 0
    summary = json.loads((out / "summary.json").read_text())
    assert summary["tool"]["name"] == "default"
    assert summary["tool"]["file"].endswith("default.toml")
    assert summary["tool_check"] is None
    # what the check prevents: hands off, the unknown 1.8 kg pulls the tool down at once
    assert summary["displacement_mm"][2] < -5.0, summary["displacement_mm"]
    assert "tool: default (1.2 kg) from" in printed and "not checked" in printed
    header = json.loads((out / "recording.csv").read_text().splitlines()[0].split(" ", 3)[3])
    assert header["tool_file"].endswith("default.toml")


def test_summary_names_the_calibration_date(
    tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    tool = tmp_path / "tool.toml"
    text = (Path(__file__).parents[1] / "configs" / "tools" / "default.toml").read_text()
    tool.write_text(text + '\n[calibration]\ndate = "2026-12-01T08:00:00+00:00"\n')
    out = tmp_path / "run"
    assert (
        main(
            [
                "guide",
                "--operator",
                "hands-off",
                "--duration",
                "0.2",
                "--rerun",
                "off",
                "--tool",
                str(tool),
                "--out",
                str(out),
            ]
        )
        == 0
    )
    printed = capsys.readouterr().out
    summary = json.loads((out / "summary.json").read_text())
    assert summary["tool"]["calibration_date"] == "2026-12-01T08:00:00+00:00"
    assert summary["tool"]["file"] == str(tool)
    assert "calibrated 2026-12-01T08:00:00" in printed
    # the report names them too, from the recording's header
    assert main(["evaluate", "report", str(out), "-o", str(tmp_path / "report")]) == 0
    page = (tmp_path / "report" / "report.html").read_text()
    assert f"from <code>{tool}</code> (calibrated 2026-12-01T08:00:00+00:00)" in page


def drifted_tool(tmp_path: Path) -> str:
    """The default probe's file with a force bias 4.5 N off along the sensor's x: a drifted
    zero that pushes the tool steadily 1.5 N beyond the 3 N dead-band (about 7.5 mm/s)."""
    text = (Path(__file__).parents[1] / "configs" / "tools" / "default.toml").read_text()
    text = text.replace("force_bias = [0.0, 0.0, 0.0]", "force_bias = [-4.5, 0.0, 0.0]")
    assert "-4.5" in text
    path = tmp_path / "drifted.toml"
    path.write_text(text)
    return str(path)


@pytest.mark.parametrize("limit_mm", [20.0])
def test_runaway_stops_within_the_distance(tmp_path: Path, limit_mm: float) -> None:
    # started with --no-tool-check: the hand wrench is the bias plus the sensor's noise, and
    # the tool creeps along with no hand's variability
    tool = drifted_tool(tmp_path)
    overrides = {"watchdog": {"max_unattended_mm": limit_mm}}
    (tmp_path / "on").mkdir()
    (tmp_path / "off").mkdir()
    summary, rec = guide(
        tmp_path / "on",
        scenario="hands-off",
        duration=6.0,
        tool=tool,
        guide_overrides=overrides,
        tool_check=False,
    )
    moved = np.linalg.norm(rec.tcp_position - rec.tcp_position[0], axis=1).max() * 1e3
    assert not summary["ok"] and summary["reason"].startswith("unattended motion"), summary
    # counted from the last window that varied as a hand's does (the start's acceleration)
    counted = float(summary["reason"].split("the tool moved ")[1].split(" mm")[0])
    assert limit_mm <= counted <= limit_mm + 0.1, summary["reason"]
    assert limit_mm < moved <= limit_mm + 5.0, moved
    # negative control: the variability condition off, the same run creeps past the limit
    off = {"watchdog": {"max_unattended_mm": limit_mm, "unattended_min_std": 0.0}}
    summary_off, rec_off = guide(
        tmp_path / "off",
        scenario="hands-off",
        duration=6.0,
        tool=tool,
        guide_overrides=off,
        tool_check=False,
    )
    moved_off = np.linalg.norm(rec_off.tcp_position - rec_off.tcp_position[0], axis=1).max()
    assert summary_off["ok"] and moved_off * 1e3 > 1.5 * limit_mm, moved_off


def test_drifted_bias_refuses_with_bias_only(
    tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    code = main(
        [
            "guide",
            "--operator",
            "hands-off",
            "--duration",
            "1",
            "--rerun",
            "off",
            "--tool",
            drifted_tool(tmp_path),
            "--out",
            str(tmp_path / "run"),
        ]
    )
    err = capsys.readouterr().err
    assert code == 2 and "hg calibrate --bias-only" in err, err


def test_guided_push_is_not_taken_for_a_runaway(tmp_path: Path) -> None:
    # the paper's push moves the tool 250 mm under a steady hand force with tremor
    summary, _ = guide(tmp_path, scenario="paper", robot_options={"profile": "realistic"})
    assert summary["ok"] and summary["reason"] == "scenario complete", summary["reason"]


@pytest.mark.slow
def test_the_right_tool_starts_every_time(tmp_path: Path) -> None:
    refused = []
    for seed in range(20):
        code = main(
            [
                "guide",
                "--operator",
                "hands-off",
                "--duration",
                "0.05",
                "--rerun",
                "off",
                "--robot-option",
                "profile=realistic",
                "--seed",
                str(seed),
                "--out",
                str(tmp_path / f"s{seed}"),
            ]
        )
        if code != 0:
            refused.append(seed)
    assert refused == []


def _guide_joint_torque(out: Path, seed: int, tool: Path | None = None) -> int:
    args = ["guide", "--wrench", "joint-torque", "--operator", "hands-off", "--duration",
            "0.05", "--rerun", "off", "--robot-option", "profile=realistic", "--seed", str(seed),
            "--out", str(out)]
    return main(args + (["--tool", str(tool)] if tool is not None else []))


@pytest.mark.slow
def test_the_right_tool_starts_every_time_on_joint_torques(tmp_path: Path) -> None:
    """The joint-torque estimate's offsets (the twin draws 0.2 N·m per joint and 2 % link-mass
    errors) reach 0.92 N·m at the TCP on seed 2: beyond the check's 0.8 N·m. Identified by
    ``hg calibrate --bias-only --wrench joint-torque`` (the tool file's ``joint_torque_bias``),
    no seed of 20 is refused."""
    assert _guide_joint_torque(tmp_path / "uncalibrated", 2) == 2  # negative control
    refused, rest = [], []
    for seed in range(20):
        cal = tmp_path / f"cal{seed}"
        assert main(["calibrate", "--wrench", "joint-torque", "--bias-only", "--robot-option",
                     "profile=realistic", "--seed", str(seed), "--out", str(cal)]) == 0
        out = tmp_path / f"s{seed}"
        if _guide_joint_torque(out, seed, cal / "tool.toml") != 0:
            refused.append(seed)
            continue
        check = json.loads((out / "summary.json").read_text())["tool_check"]
        rest.append((check["force_N"], check["torque_Nm"]))
    forces, torques = np.array(rest).T
    print(f"joint-torque rest wrench with identified offsets, 20 seeds: {forces.min():.2f} to "
          f"{forces.max():.2f} N, {torques.min():.3f} to {torques.max():.3f} N·m")
    assert refused == []
    assert torques.max() < 0.4  # half the 0.8 N·m limit
