"""`hg calibrate`: identify the tool's mass, centre of mass and the sensor bias."""

from __future__ import annotations

import datetime as _dt
import sys
from pathlib import Path
from typing import TYPE_CHECKING, Any

import typer

from hgcli.cli import common
from hgcli.viz import options as rerun_options

if TYPE_CHECKING:
    from hgcli.calibration.run import CalibrateRequest


#: The control rate of a robot that does not set its own [Hz].
DEFAULT_RATE_HZ = 1000.0


def register(app: typer.Typer) -> None:
    """Add `hg calibrate` to the app."""
    app.command(name="calibrate")(calibrate)


TOOL = typer.Option(
    "default", "--tool",
    help="The tool as mounted (configs/tools/ name or .toml file): its sensor pose, TCP and "
         "grip are used; mass and centre of mass are identified (known with --bias-only).")
POSES = typer.Option(
    None, "--poses",
    help="Pose set TOML (pose tables with q_deg, rpy_deg or gravity; docs/calibration.md); "
         "default: 12 gravity directions around where the robot is.")
BIAS_ONLY = typer.Option(
    False, "--bias-only",
    help="Re-estimate only the sensor bias f0, tau0 (two poses) with the tool's known mass "
         "and centre of mass: the drift before each session.")
OUTPUT = typer.Option(
    None, "--output",
    help="Tool file to write (replaced atomically after a successful fit); default "
         "RUN/tool.toml.")
MODEL = typer.Option(
    "auto", "--model",
    help="wrench (10-parameter model of F/T readings), joint (joint-space model of joint "
         "torques) or auto (joint for --wrench joint-torque).")
SETTLE = typer.Option(1.5, "--settle", min=0.0, help="Wait at each pose [s].")
AVERAGE = typer.Option(1.0, "--average", min=0.001, help="Sampling per pose [s].")
SPEED = typer.Option(0.3, "--speed", min=0.01, max=1.0,
                     help="Joint speed as a fraction of each joint's maximum.")
ACCELERATION = typer.Option(1.0, "--acceleration", min=0.01,
                            help="Joint acceleration limit [rad/s^2].")
MARGIN = typer.Option(10.0, "--margin", min=0.0,
                      help="Required distance from every joint limit [deg].")
OPERATOR = typer.Option(
    None, "--operator",
    help="Simulated operator scenario (sim only; configs/scenarios/ name or file); default "
         "none: nobody touches the tool.")
RATE = typer.Option(
    None, "--rate", min=1.0,
    help="Control rate [Hz]; default: the robot's own pace if it sets one (iiwa: the FRI "
         "controller's send period), else 1000.")
JOINT_STIFFNESS = typer.Option(
    False, "--joint-stiffness",
    help="Identify each joint's stiffness instead, with the tool clamped in a fixture (motor "
         "steps of about 1.5 mrad, docs/calibration.md); writes a guide config (--output, "
         "default RUN/guide.toml) that is --config with the identified [hold] joint_stiffness.")
SERVO_LAG = typer.Option(
    False, "--servo-lag",
    help="Identify how far each joint's position servo stays behind a moving command instead, "
         "the tool mounted and free (each joint moves 3 deg out and back at 0.05 and 0.15 "
         "rad/s, docs/calibration.md); writes a guide config (--output, default "
         "RUN/guide.toml) that is --config with the identified [hold] servo_lag_coulomb and "
         "servo_lag_velocity.")
GUIDE_CONFIG = typer.Option(
    None, "--config",
    help="With --joint-stiffness or --servo-lag: the guide config to start from (default the "
         "wrench source's, configs/guide.toml).")
OUT = typer.Option(
    None, "--out", "-o",
    help="Run folder for report.json and report.txt; default runs/<date-time>-calibrate "
         "(created only when the calibration succeeds).")


def calibrate(
    robot: str = common.ROBOT,
    wrench: str = common.WRENCH,
    tool: str = TOOL,
    poses: Path = POSES,
    bias_only: bool = BIAS_ONLY,
    output: Path = OUTPUT,
    model: str = MODEL,
    settle: float = SETTLE,
    average: float = AVERAGE,
    speed: float = SPEED,
    acceleration: float = ACCELERATION,
    margin: float = MARGIN,
    rate: float = RATE,
    operator: str = OPERATOR,
    robot_config: Path = common.ROBOT_CONFIG,
    robot_option: list[str] = common.ROBOT_OPTION,
    wrench_config: Path = common.WRENCH_CONFIG,
    wrench_option: list[str] = common.WRENCH_OPTION,
    out: Path = OUT,
    seed: int = common.SEED,
    rerun: rerun_options.RerunMode = rerun_options.MODE,
    rerun_file: Path = rerun_options.FILE,
    rerun_url: str = rerun_options.URL,
    joint_stiffness: bool = JOINT_STIFFNESS,
    servo_lag: bool = SERVO_LAG,
    config: Path = GUIDE_CONFIG,
) -> None:
    """Identify the tool's mass, centre of mass and the sensor bias.

    Moves the robot through poses, averages the wrench at rest, fits, prints and saves the
    report and writes the tool file that `hg guide --tool` reads.

    Refuses, with nothing written, an unreachable or ill-conditioned pose set and residuals
    that show the tool was touched or moving.

    --rerun shows the poses, the motion, the averaged wrenches and the residuals; without a
    display, auto is off; --rerun save keeps RUN/rerun.rrd, also of a refused calibration.
    """
    from hgcli import session
    from hgcli import status as status_line
    from hgcli.calibration.fit import AcceptanceLimits
    from hgcli.calibration.procedure import MotionSettings
    from hgcli.calibration.run import CalibrateRequest, run_calibrate
    from hgcli.config import resolve
    from hgcli.errors import ConfigError, HgError

    if model not in ("auto", "wrench", "joint"):
        raise ConfigError("--model", [f"{model!r}: use auto, wrench or joint"])
    scenario = None
    if operator is not None and operator.lower() != "none":
        scenario = resolve("scenarios", operator)
    robot_options = common.plugin_options(robot_config, robot_option, "--robot-option")
    wrench_options = common.plugin_options(wrench_config, wrench_option, "--wrench-option")
    if rate is None:  # a robot that sets its own pace (an FRI controller) sets the rate
        rate = common.robot_rate(robot, robot_options) or DEFAULT_RATE_HZ
    run_dir = out if out is not None else _default_run_dir()
    if joint_stiffness and servo_lag:
        raise ConfigError("--servo-lag", ["one at a time: --joint-stiffness clamps the tool, "
                                          "--servo-lag needs it free"])  # fmt: skip
    if joint_stiffness or servo_lag:
        _hold_identification(servo_lag, robot, wrench, tool, config, output, run_dir,
                             robot_options, wrench_options, seed, 1.0 / rate)  # fmt: skip
        return
    viz_options = rerun_options.RerunOptions.from_cli(rerun, rerun_file, rerun_url)
    if viz_options.mode is rerun_options.RerunMode.AUTO and not rerun_options.display_available():
        viz_options = rerun_options.RerunOptions(rerun_options.RerunMode.OFF)
    req = CalibrateRequest(
        robot=robot, wrench=wrench, tool=session.load_tool(tool), out=run_dir, output=output,
        pose_file=poses, bias_only=bias_only, model=model,  # type: ignore[arg-type]
        robot_options=robot_options, wrench_options=wrench_options, seed=seed, period=1.0 / rate,
        margin_deg=margin, scenario=scenario,
        motion=MotionSettings(speed_fraction=speed, max_acceleration=acceleration,
                              settle_s=settle, average_s=average),
        limits=AcceptanceLimits(),
    )
    viz = _open_viz(viz_options, req)
    line = None
    if status_line.enabled(sys.stdout):  # a terminal: the live line, ended before the report
        from hgcli.calibration.run import model_for

        line = status_line.CalibrationStatusLine(sys.stdout, model_for(req))
        line.progress(0.0, 0.0, "planning poses")
    try:
        with _ProgressBar(enabled=line is None) as bar:
            req.progress = bar.update if line is None else line.progress
            req.on_measured = None if line is None else line.measured
            req.viz = viz
            outcome = run_calibrate(req)
    except HgError as err:
        if viz is not None:
            viz.report(f"**refused**: {err}")
        raise
    finally:
        if line is not None:
            line.close()
        if viz is not None:
            viz.close()
    typer.echo(outcome.text)


def _hold_identification(servo_lag: bool, robot: str, wrench: str, tool: str,
                         config: Path | None, output: Path | None, run_dir: Path,
                         robot_options: dict, wrench_options: dict, seed: int,
                         period: float) -> None:  # fmt: skip
    """`hg calibrate --joint-stiffness` (hgcli.calibration.stiffness) and `--servo-lag`
    (hgcli.calibration.servolag): each writes a guide config with its [hold] values."""
    from hgcli import session
    from hgcli.config import guide_config_path

    if servo_lag:
        from hgcli.calibration.servolag import LagRequest as Request
        from hgcli.calibration.servolag import run_servo_lag as run
    else:
        from hgcli.calibration.stiffness import StiffnessRequest as Request  # type: ignore[assignment]
        from hgcli.calibration.stiffness import run_stiffness as run  # type: ignore[assignment]
    req = Request(
        robot=robot, wrench=wrench, tool=session.load_tool(tool),
        guide_path=config if config is not None else guide_config_path(wrench), out=run_dir,
        output=output, robot_options=robot_options, wrench_options=wrench_options, seed=seed,
        period=period)
    typer.echo(run(req))


def _open_viz(options: rerun_options.RerunOptions, req: CalibrateRequest) -> Any:
    """The rerun view of the calibration, or None (``--rerun off``)."""
    if not options.enabled:
        return None
    from hgcli.viz.calibration import open_calibration

    if options.resolved_mode() is rerun_options.RerunMode.SAVE and options.file is None:
        req.out.mkdir(parents=True, exist_ok=True)  # the .rrd goes into the run folder
    return open_calibration(options, req.out, req.tool, f"calibrate {req.out.name}")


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
    """A rich progress bar on stderr, driven by the procedure's progress reports, when stdout
    is not a terminal (it has the status line then) but stderr is.

    Cleared when done, so that the report (stdout) and an error (one line on stderr) stand
    alone.
    """

    def __init__(self, enabled: bool = True) -> None:
        self.enabled = enabled

    def __enter__(self) -> _ProgressBar:
        from rich.console import Console
        from rich.progress import BarColumn, Progress, TextColumn, TimeElapsedColumn

        console = Console(stderr=True)
        self._progress = None
        if self.enabled and console.is_terminal:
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
