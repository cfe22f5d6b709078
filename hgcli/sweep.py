"""Sweeps: a grid of `hg guide` runs, each in a worker process, tabulated true against reported.

A sweep file (TOML, docs/sweeps.md) names scenarios, wrench sources, parameter sets (named sets
of robot options, wrench options and guide-config overrides) and seeds; the sweep runs every
combination as an in-process :func:`hgcli.guiding.run_guide` (no live view, no teaching) in a
:class:`concurrent.futures.ProcessPoolExecutor` (spawn context), writes each run's folder, and
:mod:`hgcli.evaluate.sweep_tables` turns the runs' summaries into ``sweep.csv`` and ``sweep.md``.

A run that fails (an invalid option, a fault, a crashed worker) is a row with its reason; the
sweep goes on. Only a sweep file that does not parse or names a scenario, tool or plugin that
does not exist stops it, before anything runs.
"""

from __future__ import annotations

import json
import logging
import multiprocessing
import re
import traceback
from collections.abc import Callable, Iterable
from concurrent.futures import Future, ProcessPoolExecutor, as_completed
from concurrent.futures.process import BrokenProcessPool
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any, Literal

from pydantic import Field, field_validator, model_validator

from hgcli import registry
from hgcli.config import (
    GuideConfig,
    Strict,
    guide_config_path,
    merge_tables,
    read_toml,
    resolve,
    validate,
)
from hgcli.errors import ConfigError, HgError

log = logging.getLogger(__name__)

FORMAT_VERSION = 1
AS_CONFIGURED = "as configured"


class IdentifyStiffness(Strict):
    """A parameter set's ``identify_stiffness`` table: identify before each run, as
    `hg calibrate --joint-stiffness` does, and guide with what was identified."""

    robot_options: dict[str, Any] = Field(
        default_factory=dict,
        description="the robot options that clamp the tool, merged over the set's "
        "robot_options, e.g. { twin = { fixture = true } } on the simulator",
    )
    servo_stiffness: bool = Field(
        False,
        description="guide with the position servos' give identified too (hold.servo_stiffness, "
        "which hg calibrate --joint-stiffness writes); false: the joints' stiffness only",
    )
    servo_lag: bool = Field(
        False,
        description="also identify the servos' lag behind a moving command with the tool free "
        "(hg calibrate --servo-lag, on the set's robot_options without the clamp) and guide "
        "with it (hold.servo_lag_coulomb, servo_lag_velocity)",
    )


class ParameterSet(Strict):
    """A named set of options that every run of the set gets."""

    name: str = Field(min_length=1, max_length=100)
    description: str = ""
    robot_options: dict[str, Any] = Field(
        default_factory=dict, description="the robot plugin's options (as --robot-option)"
    )
    wrench_options: dict[str, Any] = Field(
        default_factory=dict, description="the wrench source's options (as --wrench-option)"
    )
    guide: dict[str, Any] = Field(
        default_factory=dict,
        description="guide-config overrides, merged table by table over the wrench source's "
        "guide config (configs/guide-<wrench>.toml or configs/guide.toml)",
    )
    identify_stiffness: IdentifyStiffness | None = Field(
        None,
        description="before each run, identify the joints' stiffness with the tool in a fixture "
        "on the same seed (hg calibrate --joint-stiffness) and guide with it",
    )


class SweepFile(Strict):
    """The grid: scenarios x wrench sources x parameter sets x seeds."""

    format_version: Literal[1]
    name: str = Field("sweep", min_length=1, max_length=100)
    description: str = ""
    robot: str = "sim"
    tool: str = "default"
    scenarios: list[str] = Field(min_length=1)
    wrench: list[str] = Field(min_length=1)
    seeds: int | list[int] = Field(1, description="a count (0 .. n-1) or the list of seeds")
    duration: float | None = Field(
        None, gt=0.0, description="stop each run after this long [s]; default: the scenario's end"
    )
    parameter_sets: list[ParameterSet] = Field(
        default_factory=lambda: [ParameterSet(name=AS_CONFIGURED)], min_length=1
    )
    tool_check: bool = Field(
        True, description="check the tool at rest before each run (hg guide --no-tool-check: "
        "false), e.g. off for a mock robot and source that carry no tool"
    )

    @field_validator("seeds")
    @classmethod
    def _seeds(cls, value: int | list[int]) -> int | list[int]:
        if isinstance(value, int):
            if not 1 <= value <= 10000:
                raise ValueError("a seed count is 1 to 10000")
        elif not value or len(set(value)) != len(value) or min(value) < 0:
            raise ValueError("seeds: a non-empty list of distinct seeds >= 0")
        return value

    @model_validator(mode="after")
    def _unique(self) -> SweepFile:
        for what, names in (
            ("parameter set", [p.name for p in self.parameter_sets]),
            ("scenario", self.scenarios),
            ("wrench source", self.wrench),
        ):
            dup = sorted({n for n in names if names.count(n) > 1})
            if dup:
                raise ValueError(f"{what} named twice: {', '.join(dup)}")
        slugs = [slug(p.name) for p in self.parameter_sets]
        if len(set(slugs)) != len(slugs):
            raise ValueError("two parameter sets share a folder name; rename one")
        return self

    @property
    def seed_list(self) -> list[int]:
        return list(range(self.seeds)) if isinstance(self.seeds, int) else list(self.seeds)


def slug(name: str) -> str:
    """A folder name for ``name``: ``as configured`` -> ``as-configured``."""
    text = re.sub(r"[^A-Za-z0-9._-]+", "-", name.strip()).strip("-.")
    return text or "set"


@dataclass(frozen=True)
class RunSpec:
    """One run of the grid, everything a worker process needs (plain values, picklable)."""

    index: int
    scenario: str  # its name in the sweep file
    scenario_path: str
    wrench: str
    parameter_set: str
    seed: int
    robot: str
    tool: str
    robot_options: dict[str, Any]
    wrench_options: dict[str, Any]
    guide: dict[str, Any]
    duration: float | None
    out: str
    tool_check: bool = True
    identify_stiffness: dict[str, Any] | None = None


@dataclass(frozen=True)
class RunRow:
    """One run's line of the sweep table. Lengths [mm], angles [deg], times [s].

    The precision numbers are None for a run that produced no summary (it failed before its
    first tick); the ``true_*`` ones are None for a robot without truth.
    """

    scenario: str
    wrench: str
    parameter_set: str
    seed: int
    ok: bool
    ended: str
    run_dir: str
    main_axis: str | None = None
    true_max_cross_mm: float | None = None
    reported_max_cross_mm: float | None = None
    true_orientation_change_deg: float | None = None
    reported_orientation_change_deg: float | None = None
    path_length_mm: float | None = None
    duration_s: float | None = None
    group_switches: int | None = None

    @property
    def has_numbers(self) -> bool:
        return self.reported_max_cross_mm is not None


@dataclass(frozen=True)
class Sweep:
    """A sweep file read and checked: the grid and where it came from."""

    spec: SweepFile
    source: Path
    runs: tuple[RunSpec, ...]


@dataclass
class SweepResult:
    """What :func:`run_sweep` did: the rows in grid order and the files it wrote."""

    sweep: Sweep
    rows: list[RunRow]
    out: Path
    files: dict[str, Path] = field(default_factory=dict)

    @property
    def failed(self) -> list[RunRow]:
        return [r for r in self.rows if not r.ok]


# --- reading and expanding the grid -----------------------------------------------------------


def _scenario_path(name: str, base: Path) -> Path:
    """A scenario by name (configs lookup) or by file, relative to the sweep file's folder."""
    p = Path(name)
    if p.suffix == ".toml" and not p.is_absolute() and (base / p).exists():
        return (base / p).resolve()
    path = resolve("scenarios", name)
    if not path.exists():
        raise ConfigError("scenarios", [f"{name!r}: no such scenario file"])
    return path.resolve()


def load_sweep(path: Path | str, out: Path, duration: float | None = None) -> Sweep:
    """Read a sweep file (a path, or a name under ``configs/sweeps/``) and expand its grid into
    runs under ``out``.

    ``duration`` overrides the file's. Checked now, before any run: the file's fields, the
    scenarios (names or files), the tool and the plugin names; plugin options and guide
    overrides are checked by each run (a bad one makes failed rows, not a lost sweep).

    Raises:
        ConfigError: the file does not parse, a field is invalid, or a name does not resolve.
    """
    path = resolve("sweeps", str(path))
    spec = validate(SweepFile, read_toml(path), str(path))
    base = path.parent
    scenarios = {s: _scenario_path(s, base) for s in spec.scenarios}
    resolve("tools", spec.tool)
    for kind, names in (("robot", [spec.robot]), ("wrench", spec.wrench)):
        known = registry.available(kind)
        unknown = [n for n in names if n not in known]
        if unknown:
            raise ConfigError(
                str(path),
                [
                    f"{kind}: no plugin {n!r} (installed: {', '.join(sorted(known))})"
                    for n in unknown
                ],
            )
    runs = []
    for scenario in spec.scenarios:
        for wrench in spec.wrench:
            for pset in spec.parameter_sets:
                for seed in spec.seed_list:
                    folder = out / "runs" / slug(scenario) / wrench / slug(pset.name)
                    runs.append(
                        RunSpec(
                            index=len(runs),
                            scenario=scenario,
                            scenario_path=str(scenarios[scenario]),
                            wrench=wrench,
                            parameter_set=pset.name,
                            seed=seed,
                            robot=spec.robot,
                            tool=spec.tool,
                            robot_options=dict(pset.robot_options),
                            wrench_options=dict(pset.wrench_options),
                            guide=dict(pset.guide),
                            duration=duration if duration is not None else spec.duration,
                            out=str(folder / f"seed-{seed}"),
                            tool_check=spec.tool_check,
                            identify_stiffness=None
                            if pset.identify_stiffness is None
                            else pset.identify_stiffness.model_dump(),
                        )
                    )
    return Sweep(spec, path, tuple(runs))


def guide_config(wrench: str, overrides: dict[str, Any], source: str) -> GuideConfig:
    """The wrench source's guide config (as `hg guide` picks it) with ``overrides`` merged."""
    return validate(GuideConfig, merge_tables(read_toml(guide_config_path(wrench)), overrides),
                    source)


# --- one run (in a worker process) -------------------------------------------------------------


def _row(spec: RunSpec, ok: bool, ended: str, summary: dict[str, Any] | None = None) -> RunRow:
    base = {
        "scenario": spec.scenario,
        "wrench": spec.wrench,
        "parameter_set": spec.parameter_set,
        "seed": spec.seed,
        "ok": ok,
        "ended": ended,
        "run_dir": spec.out,
    }
    if summary is None:
        return RunRow(**base)
    true_cross = summary.get("true_max_cross_deviation_mm")
    return RunRow(
        **base,
        main_axis=summary["main_axis"],
        true_max_cross_mm=None if true_cross is None else max(true_cross.values(), default=0.0),
        reported_max_cross_mm=max(summary["max_cross_deviation_mm"].values(), default=0.0),
        true_orientation_change_deg=summary.get("true_max_rotation_deg"),
        reported_orientation_change_deg=summary["max_rotation_deg"],
        path_length_mm=summary["path_length_mm"],
        duration_s=summary["duration_s"],
        group_switches=summary["group_switches"],
    )


def run_one(spec: RunSpec) -> RunRow:
    """One run of the grid: `hg guide` with ``--rerun off``, no teaching. Never raises."""
    from hgcli import session
    from hgcli.guiding import GuideRequest, run_guide

    out = Path(spec.out)
    try:
        out.mkdir(parents=True, exist_ok=True)
        source = f"parameter set {spec.parameter_set!r}: guide"
        overrides = spec.guide
        if spec.identify_stiffness is not None:
            hold = _identified_stiffness(spec, guide_config(spec.wrench, overrides, source))
            overrides = merge_tables(overrides, {"hold": hold})
        req = GuideRequest(
            robot=spec.robot,
            wrench=spec.wrench,
            tool=session.load_tool(spec.tool),
            guide=guide_config(spec.wrench, overrides, source),
            out=out,
            scenario=Path(spec.scenario_path),
            duration=spec.duration,
            robot_options=spec.robot_options,
            wrench_options=spec.wrench_options,
            seed=spec.seed,
            tool_check=spec.tool_check,
        )
        summary = run_guide(req)
    except HgError as err:
        _write_error(out, f"{err}\n")
        return _row(spec, False, f"error: {err}")
    except Exception as err:  # noqa: BLE001 - a run's bug is its row, not the sweep's end
        _write_error(out, traceback.format_exc())
        return _row(spec, False, f"crash: {type(err).__name__}: {err}")
    return _row(spec, bool(summary["ok"]), str(summary["reason"]), summary)


def _identified_stiffness(spec: RunSpec, guide: GuideConfig) -> dict[str, list[float]]:
    """The ``[hold]`` overrides identified on this run's robot and seed
    (:func:`hgcli.calibration.arm.identify`): ``joint_stiffness`` with the tool clamped, and
    where the set asks for them ``servo_stiffness`` from the same steps and the servo lags
    with the tool free, each as `hg calibrate` writes it into a guide config; written to
    ``identified.json`` in the run folder, with the joints' standard errors."""
    from hgcli import session
    from hgcli.calibration import arm
    from hgcli.calibration.hold import Bench, rounded

    asked = spec.identify_stiffness
    bench = Bench(spec.robot, spec.wrench, session.load_tool(spec.tool), spec.robot_options,
                  spec.wrench_options, spec.seed)  # fmt: skip
    found = arm.identify(bench, guide, asked.get("robot_options", {}),
                         servo_lag=asked.get("servo_lag", False))  # fmt: skip
    hold = found.hold_values(servo_stiffness=asked.get("servo_stiffness", False))
    written = {**hold, "std": rounded(found.stiffness.fit.stiffness_std)}
    (Path(spec.out) / "identified.json").write_text(json.dumps(written) + "\n", encoding="utf-8")
    return hold


def _write_error(out: Path, text: str) -> None:
    try:
        out.mkdir(parents=True, exist_ok=True)
        (out / "error.txt").write_text(text, encoding="utf-8")
    except OSError:
        log.exception("%s: cannot write error.txt", out)


# --- the pool ------------------------------------------------------------------------------------


def _pool(workers: int) -> ProcessPoolExecutor:
    # spawn: a fresh interpreter per worker; never fork a process that holds MuJoCo or threads.
    return ProcessPoolExecutor(max_workers=workers, mp_context=multiprocessing.get_context("spawn"))


def _run_pool(
    specs: Iterable[RunSpec], workers: int, done: Callable[[RunRow, RunSpec], None]
) -> list[RunSpec]:
    """Run ``specs`` in a pool of ``workers``; returns the runs lost to a broken pool."""
    lost: list[RunSpec] = []
    with _pool(workers) as pool:
        futures: dict[Future[RunRow], RunSpec] = {pool.submit(run_one, s): s for s in specs}
        for future in as_completed(futures):
            spec = futures[future]
            try:
                done(future.result(), spec)
            except BrokenProcessPool:
                lost.append(spec)
    return lost


def run_sweep(
    sweep: Sweep,
    out: Path,
    workers: int = 2,
    on_row: Callable[[RunRow, int, int], None] | None = None,
) -> SweepResult:
    """Run every run of ``sweep`` and write ``sweep.csv``, ``sweep.md`` and ``sweep.json``.

    Args:
        workers: worker processes (spawn); 0 runs them one after another in this process.
        on_row: called with each finished run's row, how many are done and how many in all.

    A worker that dies (the pool breaks) loses the runs in flight: each is run again alone in
    a fresh worker, and a run that kills its worker again is a row with that reason.
    """
    from hgcli.evaluate import sweep_tables

    out.mkdir(parents=True, exist_ok=True)
    total = len(sweep.runs)
    rows: dict[int, RunRow] = {}

    def done(row: RunRow, spec: RunSpec) -> None:
        rows[spec.index] = row
        if on_row is not None:
            on_row(row, len(rows), total)

    if workers <= 0:
        for spec in sweep.runs:
            done(run_one(spec), spec)
    else:
        lost = _run_pool(sweep.runs, workers, done)
        for spec in lost:  # alone, so a crash is this run's
            log.warning("run %s: its worker died; running it again alone", spec.out)
            if _run_pool([spec], 1, done):
                done(_row(spec, False, "crash: the worker process died (twice)"), spec)
    result = SweepResult(sweep, [rows[i] for i in range(total)], out)
    result.files = sweep_tables.write_tables(result)
    return result
