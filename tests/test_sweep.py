"""`hg evaluate sweep`: the sweep file, the grid, one run's row, the tables, and a small sweep on
the simulator in worker processes with failing runs as rows."""

from __future__ import annotations

import csv
import io
import json
from pathlib import Path

import numpy as np
import pytest
from truth_mock import SAG, TruthRobot, push_script

from hgcli import guiding, session
from hgcli.cli.main import main
from hgcli.config import merge_tables
from hgcli.errors import ConfigError, HgError
from hgcli.evaluate import sweep_tables
from hgcli.sweep import (
    AS_CONFIGURED,
    RunRow,
    RunSpec,
    load_sweep,
    run_one,
    slug,
)
from hgcli.testing import MockRobotConfig, ScriptedWrenchConfig, ScriptedWrenchSource

ROOT = Path(__file__).resolve().parent.parent


def _write(path: Path, text: str) -> Path:
    path.write_text(text)
    return path


def test_the_shipped_baseline_expands_to_its_grid(tmp_path: Path) -> None:
    sweep = load_sweep("baseline", tmp_path)  # a name under configs/sweeps/
    spec = sweep.spec
    assert spec.scenarios == ["paper", "push-x", "push-minus-x", "push-z", "push-minus-z"]
    assert spec.wrench == ["ft", "joint-torque"] and spec.seed_list == [0, 1, 2, 3, 4]
    assert [p.name for p in spec.parameter_sets] == [AS_CONFIGURED]
    p = spec.parameter_sets[0]
    assert p.robot_options == {} and p.guide == {} and p.wrench_options == {}
    assert len(sweep.runs) == 5 * 2 * 1 * 5
    first = sweep.runs[0]
    assert (first.scenario, first.wrench, first.seed) == ("paper", "ft", 0)
    assert Path(first.out) == tmp_path / "runs" / "paper" / "ft" / "as-configured" / "seed-0"
    assert len({r.out for r in sweep.runs}) == len(sweep.runs)  # one folder per run
    assert all(Path(r.scenario_path).exists() for r in sweep.runs)


def test_sweep_file_errors_stop_before_any_run(tmp_path: Path) -> None:
    base = 'format_version = 1\nwrench = ["ft"]\n'
    with pytest.raises(ConfigError, match="no-such-scenario"):
        load_sweep(
            _write(tmp_path / "a.toml", base + 'scenarios = ["no-such-scenario"]\n'), tmp_path
        )
    with pytest.raises(ConfigError, match="no plugin 'nope'"):
        load_sweep(
            _write(
                tmp_path / "b.toml",
                'format_version = 1\nwrench = ["nope"]\nscenarios = ["paper"]\n',
            ),
            tmp_path,
        )
    with pytest.raises(ConfigError, match="parameter set named twice: a"):
        load_sweep(
            _write(
                tmp_path / "c.toml",
                base + 'scenarios = ["paper"]\n[[parameter_sets]]\nname = "a"\n'
                '[[parameter_sets]]\nname = "a"\n',
            ),
            tmp_path,
        )
    with pytest.raises(ConfigError, match="colour"):
        load_sweep(
            _write(tmp_path / "d.toml", base + 'scenarios = ["paper"]\ncolour = 1\n'), tmp_path
        )
    with pytest.raises(ConfigError, match="format_version"):
        load_sweep(
            _write(tmp_path / "e.toml", 'wrench = ["ft"]\nscenarios = ["paper"]\n'), tmp_path
        )


def test_scenario_files_relative_to_the_sweep_file_and_seed_lists(tmp_path: Path) -> None:
    (tmp_path / "mine.toml").write_text((ROOT / "configs" / "scenarios" / "paper.toml").read_text())
    f = _write(
        tmp_path / "s.toml",
        'format_version = 1\nwrench = ["ft"]\nscenarios = ["mine.toml"]\nseeds = [3, 7]\n',
    )
    sweep = load_sweep(f, tmp_path / "out", duration=0.5)
    assert [r.seed for r in sweep.runs] == [3, 7]
    assert sweep.runs[0].scenario_path == str((tmp_path / "mine.toml").resolve())
    assert sweep.runs[0].duration == 0.5


def test_merge_and_slug() -> None:
    base = {"mode": "precision", "hold": {"gain_linear": 30.0, "gain_angular": 30.0}}
    merged = merge_tables(base, {"hold": {"gain_linear": 50.0}, "rate_hz": 500.0})
    assert merged == {
        "mode": "precision",
        "hold": {"gain_linear": 50.0, "gain_angular": 30.0},  # the other key of the table stays
        "rate_hz": 500.0,
    }
    assert base["hold"]["gain_linear"] == 30.0  # not modified
    assert slug("as configured") == "as-configured" and slug("k=50 / 2") == "k-50-2"


def _spec(tmp_path: Path, **kw) -> RunSpec:  # noqa: ANN003
    values = {
        "index": 0,
        "scenario": "paper",
        "scenario_path": str(ROOT / "configs" / "scenarios" / "paper.toml"),
        "wrench": "ft",
        "parameter_set": "p",
        "seed": 0,
        "robot": "sim",
        "tool": "default",
        "robot_options": {},
        "wrench_options": {},
        "guide": {},
        "duration": 2.0,
        "out": str(tmp_path / "run"),
    }
    values.update(kw)
    return RunSpec(**values)


def test_one_run_row_is_its_summary(tmp_path: Path, monkeypatch) -> None:  # noqa: ANN001
    """A run in this process on the mock robot with a known truth: the row holds its summary."""

    def make_plugins(robot_name, wrench_name, context, robot_options, wrench_options):  # noqa: ANN001, ANN202
        robot = TruthRobot(MockRobotConfig(), context)
        push = push_script(context.tool, np.array([0.0, 15.0, 0.0]), 0.2, 1.4)
        return session.Plugins(robot, ScriptedWrenchSource(ScriptedWrenchConfig(), context, push))

    monkeypatch.setattr(guiding.session, "make_plugins", make_plugins)
    # The scripted push is steady, no hand's: the unattended-motion stop is off for it, and the
    # mock carries no tool to check.
    row = run_one(_spec(tmp_path, tool_check=False,
                        guide={"hold": {"gain_linear": 30.0},
                               "watchdog": {"unattended_min_std": 0.0}}))
    assert row.ok and row.ended == "duration 2 s reached"
    assert row.main_axis == "y"

    s = json.loads((tmp_path / "run" / "summary.json").read_text())
    assert row.reported_max_cross_mm == max(s["max_cross_deviation_mm"].values())
    assert row.true_max_cross_mm == max(s["true_max_cross_deviation_mm"].values())
    assert row.true_max_cross_mm == pytest.approx(SAG * s["displacement_mm"][1], rel=0.05)
    assert row.true_orientation_change_deg == s["true_max_rotation_deg"]
    assert row.path_length_mm == s["path_length_mm"]


def test_a_bad_guide_override_is_a_row_with_its_reason(tmp_path: Path) -> None:
    row = run_one(_spec(tmp_path, guide={"hold": {"gain_linear": -1.0}}))
    assert not row.ok and row.ended.startswith("error: ")
    assert "hold.gain_linear" in row.ended and not row.has_numbers
    assert "hold.gain_linear" in (tmp_path / "run" / "error.txt").read_text()


def _row(seed: int, true: float | None, reported: float | None, ok: bool = True) -> RunRow:
    return RunRow(
        "paper",
        "ft",
        AS_CONFIGURED,
        seed,
        ok,
        "scenario complete" if ok else "error: x",
        "r",
        main_axis="y" if reported is not None else None,
        true_max_cross_mm=true,
        reported_max_cross_mm=reported,
        true_orientation_change_deg=None if true is None else 10 * true,
        reported_orientation_change_deg=None if reported is None else 10 * reported,
        path_length_mm=None if reported is None else 250.0,
    )


def test_tables_median_and_worst_over_the_seeds() -> None:
    rows = [
        _row(0, 0.3, 0.01),
        _row(1, 0.5, 0.03),
        _row(2, 0.1, 0.02),
        _row(3, None, None, ok=False),
    ]
    (g,) = sweep_tables.summarize(rows)
    assert (g.runs, g.failed) == (4, 1)
    assert (g.true_cross.median, g.true_cross.worst) == (0.3, 0.5)  # by hand: 0.1, 0.3, 0.5
    assert (g.reported_cross.median, g.reported_cross.worst) == (0.02, 0.03)
    assert g.true_rotation.worst == pytest.approx(5.0)
    table = list(csv.DictReader(io.StringIO(sweep_tables.csv_text(rows))))
    assert [r["seed"] for r in table] == ["0", "1", "2", "3"]
    assert float(table[1]["true_max_cross_mm"]) == 0.5
    assert (
        table[3]["ok"] == "0"
        and table[3]["true_max_cross_mm"] == ""
        and table[3]["ended"] == "error: x"
    )
    (line,) = sweep_tables.summary_rows([g])
    assert line[5:9] == ["0.3000", "0.5000", "0.0200", "0.0300"]  # true, then reported


@pytest.mark.slow
def test_a_small_sweep_on_the_simulator(tmp_path: Path, capsys) -> None:  # noqa: ANN001
    """2 scenarios x 1 source x 2 seeds in 2 worker processes, and a parameter set with an
    invalid robot option whose runs fail: the table has every run, the failures with their
    reason."""
    f = _write(
        tmp_path / "small.toml",
        """
format_version = 1
name = "small"
scenarios = ["paper", "push-z"]
wrench = ["ft"]
seeds = 2
duration = 0.8

[[parameter_sets]]
name = "as configured"

[[parameter_sets]]
name = "bad option"
robot_options = { no_such_option = 1 }
""",
    )
    out = tmp_path / "out"
    assert main(["evaluate", "sweep", str(f), "-o", str(out), "--workers", "2"]) == 1
    printed = capsys.readouterr()
    assert "[8/8]" in printed.out and "4 of 8 runs failed" in printed.err
    rows = list(csv.DictReader(io.StringIO((out / "sweep.csv").read_text())))
    assert [(r["scenario"], r["parameter_set"], r["seed"]) for r in rows] == [
        (s, p, k)
        for s in ("paper", "push-z")
        for p in ("as configured", "bad option")
        for k in "01"
    ]
    good = [r for r in rows if r["parameter_set"] == "as configured"]
    bad = [r for r in rows if r["parameter_set"] == "bad option"]
    for r in good:
        assert r["ok"] == "1" and r["ended"] == "duration 0.8 s reached"
        assert r["main_axis"] in ("y", "z") and float(r["reported_max_cross_mm"]) >= 0.0
        assert r["true_max_cross_mm"] != ""  # the simulator has the truth
        assert (Path(r["run_dir"]) / "recording.csv").exists()
    for r in bad:
        assert r["ok"] == "0" and "no_such_option" in r["ended"] and r["true_max_cross_mm"] == ""
        assert (Path(r["run_dir"]) / "error.txt").exists()
    md = (out / "sweep.md").read_text()
    assert "## Median and worst over the seeds" in md and "## Failed runs" in md
    assert "| paper | ft | as configured | 2 | 0 |" in md
    assert "| push-z | ft | bad option | 2 | 2 | - |" in md
    assert "cross mm true median | cross mm true worst | cross mm reported median" in md


CRASHER = '''
import os

from hgcli.testing import MockRobot


class CrashingRobot(MockRobot):
    """A mock robot whose process dies on open with seed 1, as a simulator's crash would."""

    def _open(self):
        if self.context.seed == 1:
            os._exit(3)
        super()._open()
'''


def test_a_run_that_kills_its_worker_is_a_row(tmp_path: Path, monkeypatch) -> None:  # noqa: ANN001
    """The worker of seed 1 dies (the pool breaks): that run is retried alone, dies again and
    is a row with the reason; seed 0 is unaffected. (The plugin is installed on sys.path, which
    the spawned workers inherit.)"""
    (tmp_path / "crash_plugin.py").write_text(CRASHER)
    dist = tmp_path / "crash_plugin-1.0.dist-info"
    dist.mkdir()
    (dist / "METADATA").write_text("Metadata-Version: 2.1\nName: crash-plugin\nVersion: 1.0\n")
    (dist / "entry_points.txt").write_text(
        "[hgcli.robots]\ncrasher = crash_plugin:CrashingRobot\n"
        "[hgcli.wrench_sources]\nscripted-test = hgcli.testing:ScriptedWrenchSource\n"
    )
    monkeypatch.syspath_prepend(str(tmp_path))
    f = _write(
        tmp_path / "crash.toml",
        'format_version = 1\nrobot = "crasher"\nwrench = ["scripted-test"]\n'
        'scenarios = ["paper"]\nseeds = 2\nduration = 0.05\ntool_check = false\n',
    )
    from hgcli.sweep import run_sweep

    result = run_sweep(load_sweep(f, tmp_path / "out"), tmp_path / "out", workers=2)
    ok, crashed = result.rows
    assert ok.ok and ok.seed == 0 and ok.ended == "duration 0.05 s reached"
    assert not crashed.ok and crashed.seed == 1
    assert crashed.ended == "crash: the worker process died (twice)"
    assert "crash: the worker process died" in (tmp_path / "out" / "sweep.md").read_text()


def test_identify_stiffness_passes_what_was_identified_to_the_guide(
    tmp_path: Path, monkeypatch  # noqa: ANN001
) -> None:
    """The identified joints' stiffness, and the servos' give where the set asks for it, reach
    the run's guide config and its identified.json; an unknown key of the table is an error
    before any run."""
    from types import SimpleNamespace

    from hgcli.calibration import stiffness

    joints, servos = np.arange(1.0, 8.0) * 1e4, np.array([4e4, 5e4, 2e4, 2e4, 1e3, 1e3, np.inf])
    result = SimpleNamespace(fit=SimpleNamespace(stiffness=joints, stiffness_std=joints * 0.01),
                             servo_stiffness=servos)
    monkeypatch.setattr(stiffness, "identify_on", lambda *args: result)
    from hgcli.calibration import servolag

    lags = SimpleNamespace(coulomb=np.full(7, 1.5e-3), velocity=np.full(7, 0.016))
    monkeypatch.setattr(servolag, "identify_on", lambda *args: lags)
    seen = []

    def fake_run_guide(req):  # noqa: ANN001, ANN202
        seen.append(req.guide.hold)
        raise HgError("stop here")

    monkeypatch.setattr(guiding, "run_guide", fake_run_guide)
    for servo in (True, False):
        out = tmp_path / f"servo-{servo}"
        run_one(_spec(tmp_path, out=str(out),
                      identify_stiffness={"robot_options": {}, "servo_stiffness": servo}))
        written = json.loads((out / "identified.json").read_text())
        assert written["joint_stiffness"] == list(joints)
        assert list(seen[-1].joint_stiffness) == list(joints)
        if servo:  # no give (inf) is written as the config's largest value
            assert written["servo_stiffness"][-1] == 1e9
            assert list(seen[-1].servo_stiffness) == written["servo_stiffness"]
        else:
            assert "servo_stiffness" not in written and seen[-1].servo_stiffness is None
        assert seen[-1].servo_lag_coulomb is None  # not asked for
    out = tmp_path / "lag"
    run_one(_spec(tmp_path, out=str(out), identify_stiffness={"robot_options": {},
                                                              "servo_lag": True}))  # fmt: skip
    written = json.loads((out / "identified.json").read_text())
    assert written["servo_lag_coulomb"] == [1.5e-3] * 7 == list(seen[-1].servo_lag_coulomb)
    assert written["servo_lag_velocity"] == [0.016] * 7 == list(seen[-1].servo_lag_velocity)

    text = 'format_version = 1\nwrench = ["ft"]\nscenarios = ["paper"]\n[[parameter_sets]]\n'
    with pytest.raises(ConfigError, match="servo_stifness"):
        load_sweep(_write(tmp_path / "f.toml", text + 'name = "a"\nidentify_stiffness = '
                          '{ servo_stifness = true }\n'), tmp_path)
