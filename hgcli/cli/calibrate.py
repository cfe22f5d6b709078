"""`hg calibrate`: identify the tool's mass, centre of mass and the sensor bias."""

from __future__ import annotations

import datetime as _dt
from pathlib import Path

import typer

from hgcli.cli import common


def register(app: typer.Typer) -> None:
    """Add `hg calibrate` to the app."""
    app.command(name="calibrate")(calibrate)


def calibrate(
    robot: str = common.ROBOT,
    wrench: str = common.WRENCH,
    tool: str = typer.Option(
        "default", "--tool",
        help="The tool as mounted (configs/tools/ name or .toml file): its sensor pose, TCP and "
             "grip are used; mass and centre of mass are identified (known with --bias-only)."),
    poses: Path = typer.Option(
        None, "--poses",
        help="Pose set TOML ([[pose]] with q_deg, rpy_deg or gravity; docs/calibration.md); "
             "default: 12 gravity directions around where the robot is."),
    bias_only: bool = typer.Option(
        False, "--bias-only",
        help="Re-estimate only the sensor bias f0, tau0 (two poses) with the tool's known mass "
             "and centre of mass: the drift before each session."),
    output: Path = typer.Option(
        None, "--output",
        help="Tool file to write (replaced atomically after a successful fit); default "
             "RUN/tool.toml."),
    model: str = typer.Option(
        "auto", "--model",
        help="wrench (10-parameter model of F/T readings), joint (joint-space model of joint "
             "torques) or auto (joint for --wrench joint-torque)."),
    settle: float = typer.Option(1.5, "--settle", min=0.0, help="Wait at each pose [s]."),
    average: float = typer.Option(1.0, "--average", min=0.001, help="Sampling per pose [s]."),
    speed: float = typer.Option(0.3, "--speed", min=0.01, max=1.0,
                                help="Joint speed as a fraction of each joint's maximum."),
    acceleration: float = typer.Option(1.0, "--acceleration", min=0.01,
                                       help="Joint acceleration limit [rad/s^2]."),
    margin: float = typer.Option(10.0, "--margin", min=0.0,
                                 help="Required distance from every joint limit [deg]."),
    operator: str = typer.Option(
        None, "--operator",
        help="Simulated operator scenario (sim only; configs/scenarios/ name or file); default "
             "none: nobody touches the tool."),
    robot_config: Path = common.ROBOT_CONFIG,
    wrench_config: Path = common.WRENCH_CONFIG,
    out: Path = typer.Option(
        None, "--out", "-o",
        help="Run folder for report.json and report.txt; default runs/<date-time>-calibrate "
             "(created only when the calibration succeeds)."),
    seed: int = common.SEED,
) -> None:
    """Move the robot through poses, average the wrench at rest, and identify the tool.

    Prints and saves the report (mass, centre of mass, f0, tau0 with uncertainties, residual
    RMS, condition number) and writes the tool file `hg guide --tool` reads. Refuses, with
    nothing written, an unreachable or ill-conditioned pose set and residuals that show the tool
    was touched or moving.
    """
    from hgcli import session
    from hgcli.calibration.fit import AcceptanceLimits
    from hgcli.calibration.procedure import MotionSettings
    from hgcli.calibration.run import CalibrateRequest, run_calibrate
    from hgcli.config import resolve
    from hgcli.errors import ConfigError

    if model not in ("auto", "wrench", "joint"):
        raise ConfigError("--model", [f"{model!r}: use auto, wrench or joint"])
    scenario = None
    if operator is not None and operator.lower() != "none":
        scenario = resolve("scenarios", operator)
    with _ProgressBar() as bar:
        req = CalibrateRequest(
            robot=robot, wrench=wrench, tool=session.load_tool(tool),
            out=out if out is not None else _default_run_dir(), output=output,
            pose_file=poses, bias_only=bias_only, model=model,  # type: ignore[arg-type]
            robot_options=session.options_from(robot_config),
            wrench_options=session.options_from(wrench_config), seed=seed,
            margin_deg=margin, scenario=scenario,
            motion=MotionSettings(speed_fraction=speed, max_acceleration=acceleration,
                                  settle_s=settle, average_s=average),
            limits=AcceptanceLimits(), progress=bar.update,
        )
        outcome = run_calibrate(req)
    typer.echo(outcome.text)


def _default_run_dir() -> Path:
    """runs/<date-time>-calibrate, not created yet (it is made only after a successful fit)."""
    stamp = _dt.datetime.now().strftime("%Y%m%d-%H%M%S")
    path = Path("runs") / f"{stamp}-calibrate"
    k = 1
    while path.exists():
        path = Path("runs") / f"{stamp}-calibrate-{k}"
        k += 1
    return path


class _ProgressBar:
    """A rich progress bar on stderr, driven by the procedure's progress reports.

    Shown only on a terminal, and cleared when done, so that the report (stdout) and an error
    (one line on stderr) stand alone.
    """

    def __enter__(self) -> _ProgressBar:
        from rich.console import Console
        from rich.progress import BarColumn, Progress, TextColumn, TimeElapsedColumn

        console = Console(stderr=True)
        self._progress = None
        if console.is_terminal:
            self._progress = Progress(
                TextColumn("{task.description:<44}"), BarColumn(),
                TextColumn("{task.completed:>6.1f}/{task.total:.1f} s robot time"),
                TimeElapsedColumn(), console=console, transient=True)
            self._progress.__enter__()
            self._task = self._progress.add_task("planning poses", total=1.0)
        return self

    def update(self, done: float, total: float, what: str) -> None:
        if self._progress is not None:
            self._progress.update(self._task, completed=done, total=total, description=what)

    def __exit__(self, *exc: object) -> None:
        if self._progress is not None:
            self._progress.__exit__(None, None, None)
