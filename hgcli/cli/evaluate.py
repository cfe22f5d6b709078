"""`hg evaluate`: how precise a guided path was (path-error table, HTML report)."""

from __future__ import annotations

import json
import sys
import warnings
from collections.abc import Iterator
from contextlib import contextmanager
from pathlib import Path

import typer

from hgcli.viz import options as rerun_options

evaluate_app = typer.Typer(
    name="evaluate",
    no_args_is_help=True,
    add_completion=False,
    help="Measure how precise a guided path was: deviation from a nominal path, drift, report.",
)

NOMINAL = typer.Option(
    "auto",
    "--nominal",
    help="auto (a straight line from each segment's start along the guided axis, as in the "
    "paper) or a nominal file: line, polyline, plane or taught waypoints "
    "(TOML or JSON, docs/evaluate.md).",
)
RECORDING = typer.Argument(..., help="recording.csv of a run, or the run folder.")
RECORDINGS = typer.Argument(..., help="Recordings (or run folders) to report.")
OUT = typer.Option(..., "--out", "-o", help="Folder for report.html and the PNGs.")
JSON = typer.Option(False, "--json", help="Print JSON (mm, deg, s) for scripts.")


@contextmanager
def _warnings_as_lines() -> Iterator[None]:
    """Show warnings (a truncated recording) as one line each on stderr."""
    with warnings.catch_warnings(record=True) as caught:
        warnings.simplefilter("always")
        try:
            yield
        finally:
            for w in caught:
                print(f"hg: warning: {w.message}", file=sys.stderr)


def _nominal(value: str):  # -> NominalPath | None
    from hgcli.evaluate import load_nominal

    return None if value.strip().lower() == "auto" else load_nominal(Path(value))


def _evaluate(recordings: list[Path], nominal: str) -> list:
    from hgcli.evaluate import evaluate_file

    with _warnings_as_lines():
        nom = _nominal(nominal)
        return [evaluate_file(r, nom) for r in recordings]


@evaluate_app.command(name="path-error")
def path_error(
    recording: Path = RECORDING,
    nominal: str = NOMINAL,
    as_json: bool = JSON,
) -> None:
    """Deviation of the measured TCP path from its nominal path, per motion segment.

    For each segment: path length, duration, max / RMS / final deviation per base axis in mm,
    orientation deviation and change in degrees, motion-group switches, peak and mean speed;
    for each hands-off interval: the drift. A simulated run's recording also has the true TCP:
    each number then comes twice, "true" (simulation) and "reported" (as the robot reports it).
    A recording without motion gets its drift only.
    """
    from hgcli.evaluate import format_result, to_json

    (res,) = _evaluate([recording], nominal)
    typer.echo(json.dumps(to_json(res), indent=2) if as_json else format_result(res))


REPORT_RERUN = typer.Option(
    rerun_options.RerunMode.OFF, "--rerun", case_sensitive=False,
    help="A rerun replay of each recording: off (default: each run keeps its own rerun.rrd), "
         "save (OUT/<run>.rrd), spawn (local viewer and the file), connect (viewer at "
         "--rerun-url), auto (a viewer when a display is present, else save).")


@evaluate_app.command(name="report")
def report(
    recordings: list[Path] = RECORDINGS,
    out: Path = OUT,
    nominal: str = NOMINAL,
    rerun: rerun_options.RerunMode = REPORT_RERUN,
    rerun_file: Path = rerun_options.FILE,
    rerun_url: str = rerun_options.URL,
) -> None:
    """A self-contained HTML report with figures; several recordings are compared side by side.

    Figures: position along the guided axis and hand force (the paper's Fig. 6), nominal against
    real path (Fig. 7), raw against compensated wrench, motion-group timeline, loop period.
    """
    from hgcli.evaluate import format_comparison
    from hgcli.evaluate.report import write_report

    viz_options = rerun_options.RerunOptions.from_cli(rerun, rerun_file, rerun_url)
    results = _evaluate(recordings, nominal)
    files = write_report(results, out)
    if viz_options.enabled:
        from hgcli.evaluate import recording_path
        from hgcli.viz.replay import replay_recordings

        for stream in replay_recordings([recording_path(r) for r in recordings], viz_options, out):
            typer.echo(f"rerun: {stream.describe()}")
    if len(results) > 1:
        typer.echo(format_comparison(results))
    else:
        for line in _one_line(results[0]):
            typer.echo(line)
    typer.echo(f"report: {files.html}  (open it in a browser; figures in {out})")


@evaluate_app.command(name="sweep")
def sweep(
    sweep_file: str = typer.Argument(
        ..., help="The sweep file (TOML, docs/sweeps.md), or a name under configs/sweeps/."
    ),
    out: Path = typer.Option(..., "--out", "-o", help="Folder for the runs and sweep.csv/.md."),
    workers: int = typer.Option(
        2, "--workers", "-j", min=0, help="Worker processes (0: one run after another here)."
    ),
    duration: float = typer.Option(
        None, "--duration", help="Stop each run after this many seconds (over the file's)."
    ),
) -> None:
    """Run a grid of hand-guiding runs and tabulate their precision, true and reported.

    Scenarios x wrench sources x parameter sets x seeds, each run as `hg guide --rerun off` in
    a worker process, its folder under OUT/runs/; then OUT/sweep.csv (one row per run) and
    OUT/sweep.md (median and worst over the seeds, then every run). A failing run is a row with
    its reason; the exit code is then 1.
    """
    from hgcli.sweep import load_sweep, run_sweep

    spec = load_sweep(sweep_file, out, duration)
    typer.echo(f"sweep {spec.spec.name}: {len(spec.runs)} runs, {workers} workers, into {out}")

    def progress(row, done: int, total: int) -> None:  # noqa: ANN001 - a RunRow
        numbers = (
            f"cross {row.reported_max_cross_mm:.4f} mm reported"
            + (
                f", {row.true_max_cross_mm:.4f} mm true"
                if row.true_max_cross_mm is not None
                else ""
            )
            if row.has_numbers
            else "no numbers"
        )
        typer.echo(
            f"[{done}/{total}] {row.scenario} {row.wrench} {row.parameter_set!r} seed {row.seed}: "
            f"{numbers} ({row.ended})"
        )

    result = run_sweep(spec, out, workers, progress)
    typer.echo(f"table: {result.files['csv']}  summary: {result.files['md']}")
    if result.failed:
        typer.echo(f"{len(result.failed)} of {len(result.rows)} runs failed", err=True)
        raise typer.Exit(1)


def _one_line(r) -> list[str]:  # noqa: ANN001 - a PathError (imported lazily)
    """The headline of one evaluated run: one line per view of the TCP (true first)."""
    lines = []
    for view in r.views:
        label = f", {view.label}" if r.has_truth else ""
        if view.main is not None:
            lines.append(
                f"{r.name}{label}: max deviation {view.max_deviation * 1e3:.4f} mm, RMS "
                f"{view.rms_deviation * 1e3:.4f} mm over {view.main.path_length * 1e3:.1f} mm"
            )
        else:
            lines.append(
                f"{r.name}{label}: no motion; max drift {(view.max_drift or 0.0) * 1e3:.4f} mm"
            )
    return lines


def register(app: typer.Typer) -> None:
    """Add `hg evaluate` to the main app."""
    app.add_typer(evaluate_app, name="evaluate")
