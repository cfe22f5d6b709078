"""The live status line of `hg guide` on a terminal (hgcli/status.py)."""

from __future__ import annotations

import io
from pathlib import Path

from hgcli import session
from hgcli.cli.common import default_guide_config, default_scenario
from hgcli.guiding import GuideRequest, run_guide
from hgcli.status import Status, enabled, format_status


class Terminal(io.StringIO):
    def isatty(self) -> bool:
        return True


def test_the_line_shows_its_units() -> None:
    line = format_status(Status("y", 41.5, 15.2, 120.25, 0.012, 3, "Ctrl-C: stop"))
    assert line == ("group y      speed   41.5 mm/s  hand  15.2 N  moved  120.25 mm  "
                    "off-axis  0.012 mm  late 3  |  Ctrl-C: stop")


def test_only_on_a_terminal() -> None:
    assert enabled(Terminal())
    assert not enabled(io.StringIO())  # a file or a pipe: no line


def _run(out: Path, status: io.StringIO | None) -> dict:
    return run_guide(GuideRequest(
        robot="sim", wrench="ft", tool=session.load_tool("default"),
        guide=session.load_guide_config(default_guide_config("ft")),
        scenario=default_scenario("sim", "teach"), out=out, waypoints=out / "waypoints.toml",
        robot_options={"profile": "ideal"}, status=status,
    ))


def test_guiding_shows_the_group_and_confirms_every_waypoint(tmp_path: Path) -> None:
    term = Terminal()
    summary = _run(tmp_path / "on", term)
    text = term.getvalue()
    lines = [x for x in text.split("\r") if x.startswith("group")]
    assert len(lines) > 10  # about ten a second of robot time
    assert any(x.startswith("group y") or x.startswith("group x") for x in lines)
    assert "mm/s" in text and "late" in text and "Ctrl-C: stop" in text
    recorded = [x for x in text.split("\r") if x.startswith("recorded ")]
    assert len(recorded) == len(summary["waypoints"]) > 0  # one confirmation per waypoint
    assert text.endswith("\n")


# -- hg calibrate ----------------------------------------------------------------------------

QUICK = ["--speed", "1.0", "--acceleration", "4", "--settle", "0.4", "--average", "0.2",
         "--robot-option", "profile=ideal", "--rerun", "off"]


def test_the_calibration_line_shows_its_units() -> None:
    from hgcli.status import CalibrationStatus, format_calibration_status

    line = format_calibration_status(CalibrationStatus(
        3, 12, "tilt 45 deg", "measuring", 12.25, 57.0, 2, (0.0021, 0.00015)))
    assert line == ("pose 3/12 measuring  robot time  12.2/57.0 s  measured 2  residual so far "
                    "0.0021 N, 0.150 mN·m  |  Ctrl-C: stop")
    line = format_calibration_status(CalibrationStatus(0, 0, "", "planning poses", 0.0, 0.0,
                                                       0, None))
    assert line.startswith("planning poses") and "residual so far -" in line


def _calibrate(monkeypatch, tmp_path: Path, stdout: io.StringIO) -> int:
    import sys

    from hgcli.cli.main import main

    monkeypatch.setattr(sys, "stdout", stdout)
    return main(["calibrate", "--out", str(tmp_path / "run"), *QUICK])


def test_calibrating_shows_pose_phase_and_residual_on_a_terminal(monkeypatch,
                                                                 tmp_path: Path) -> None:
    term = Terminal()
    assert _calibrate(monkeypatch, tmp_path, term) == 0
    text = term.getvalue()
    lines = [x.rstrip() for x in text.split("\r") if x.startswith(("pose ", "planning"))]
    assert lines[0].startswith("planning poses")
    assert {"moving", "settling", "measuring"} <= {x.split()[2] for x in lines[1:]}
    assert any(x.startswith("pose 12/12") for x in lines)
    residuals = [x.split("residual so far ")[1] for x in lines]
    assert residuals[1] == "-  |  Ctrl-C: stop"  # nothing to fit yet
    assert any(" N, " in r for r in residuals[-5:])  # a fit of the poses measured so far
    # the report comes after the line, on a line of its own
    assert "\ncalibrated tool" in text


def test_no_calibration_line_when_stdout_is_not_a_terminal(monkeypatch, tmp_path: Path) -> None:
    out = io.StringIO()  # negative control: a file or a pipe
    assert _calibrate(monkeypatch, tmp_path, out) == 0
    assert "\r" not in out.getvalue() and "residual so far" not in out.getvalue()
    assert out.getvalue().startswith("calibrated tool")
