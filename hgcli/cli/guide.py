"""`hg guide`: run precise hand-guiding."""

from __future__ import annotations

import json
import sys
from pathlib import Path

import typer

from hgcli.cli import common
from hgcli.viz import options as rerun_options


def guide(
    robot: str = common.ROBOT,
    wrench: str = common.WRENCH,
    tool: str = common.TOOL,
    operator: str = typer.Option(
        None,
        "--operator",
        help="Simulated operator scenario (configs/scenarios/ name or file): paper, tilt, spin, "
        "hands-off; default paper on the simulator; 'none' for no operator.",
    ),
    config: Path = typer.Option(
        None,
        "--config",
        help="Guide config TOML (dead-bands, limits, hold); default configs/guide-<wrench>.toml "
        "or configs/guide.toml.",
    ),
    mode: str = typer.Option(
        None,
        "--mode",
        help="precision (the paper's motion groups), exclusive (one group at a "
        "time) or free (plain 6-axis admittance, the baseline).",
    ),
    rate: float = typer.Option(
        None,
        "--rate",
        help="Control rate [Hz]; default: the robot's own pace if it sets one (iiwa: the "
        "FRI controller's send period), else the guide config's rate_hz (1000).",
    ),
    duration: float = typer.Option(
        None,
        "--duration",
        help="Stop after this many seconds of robot time; default: when the "
        "scenario ends (simulator) or Ctrl-C.",
    ),
    viewer: bool = typer.Option(
        False,
        "--viewer",
        help="Open MuJoCo's viewer and guide the tool with the mouse "
        "(double-click the tool, Ctrl + right-drag).",
    ),
    waypoints: Path = typer.Option(
        None,
        "--waypoints",
        help="Teach: the waypoints file poses are recorded to "
        "(default RUN/waypoints.toml; see docs/teach.md).",
    ),
    dwell: float = typer.Option(
        0.0,
        "--dwell",
        help="Teach: record the pose when the tool has rested this many "
        "seconds after a motion (0: off).",
    ),
    keys: bool = typer.Option(
        None,
        "--keys/--no-keys",
        help="Teach: Enter or space records the pose (default: on "
        "when the terminal is interactive).",
    ),
    tool_check: bool = typer.Option(
        True,
        "--tool-check/--no-tool-check",
        help="Before guiding, hold still for 0.2 s and refuse to start when the compensated "
        "wrench at rest says the tool file does not match the mounted tool "
        "(docs/tool-check.md).",
    ),
    robot_config: Path = common.ROBOT_CONFIG,
    robot_option: list[str] = common.ROBOT_OPTION,
    wrench_config: Path = common.WRENCH_CONFIG,
    wrench_option: list[str] = common.WRENCH_OPTION,
    out: Path = common.OUT,
    seed: int = common.SEED,
    rerun: rerun_options.RerunMode = rerun_options.MODE,
    rerun_file: Path = rerun_options.FILE,
    rerun_url: str = rerun_options.URL,
) -> None:
    """Hand-guide the robot: the tool moves along one base axis, tilts or spins, as pushed.

    Writes RUN/recording.csv (every control tick, docs/recording-format.md) and
    RUN/summary.json, and prints the summary: duration, distance moved and the largest
    deviation off the guided axis.
    """
    from hgcli import session
    from hgcli import status as status_line
    from hgcli.config import resolve
    from hgcli.errors import ConfigError
    from hgcli.guiding import GuideRequest, run_guide

    if mode is not None and mode not in MODES:  # named as the option, not the config file
        raise ConfigError("--mode", [f"{mode!r}: expected one of {', '.join(MODES)}"])
    if duration is not None and not duration > 0.0:
        raise ConfigError("--duration", [f"{duration:g}: must be a positive number of seconds"])

    cfg_path = config or common.default_guide_config(wrench)
    robot_options = common.plugin_options(robot_config, robot_option, "--robot-option")
    if viewer:
        robot_options["viewer"] = True
    if rate is None:  # a robot that sets its own pace sets the rate
        rate = common.robot_rate(robot, robot_options)
    guide_cfg = session.load_guide_config(cfg_path, {"mode": mode, "rate_hz": rate})
    scenario = None if viewer else common.default_scenario(robot, operator)
    viz_options = rerun_options.RerunOptions.from_cli(rerun, rerun_file, rerun_url)
    wrench_options = common.plugin_options(wrench_config, wrench_option, "--wrench-option")
    tool_cfg = session.load_tool(tool)
    tool_path = resolve("tools", tool)
    existed = out is not None and out.exists()
    run = common.run_dir(out, "guide")
    req = GuideRequest(
        robot=robot,
        wrench=wrench,
        tool=tool_cfg,
        tool_path=tool_path,
        tool_check=tool_check,
        guide=guide_cfg,
        scenario=scenario,
        duration=duration,
        robot_options=robot_options,
        wrench_options=wrench_options,
        out=run,
        seed=seed,
        waypoints=waypoints or run / "waypoints.toml",
        dwell=dwell or None,
        keys=sys.stdin.isatty() if keys is None else keys,
        rerun=viz_options,
        status=sys.stdout if status_line.enabled(sys.stdout) else None,
    )
    try:
        summary = run_guide(req)
    except BaseException:
        if not existed:  # a refused or failed start leaves no empty run folder
            common.remove_if_empty(run)
        raise
    typer.echo(format_summary(summary))
    if summary.get("interrupted"):  # held and flushed: the recording is complete to here
        raise typer.Exit(130)  # `hg` says why (hgcli.cli.main)
    if not summary["ok"]:
        raise typer.Exit(1)


MODES = ("precision", "exclusive", "free")


def format_summary(s: dict) -> str:
    lines = [
        f"run: {s['run_dir']}",
        f"ended: {s['reason']}",
        f"duration: {s['duration_s']:.3f} s  ({s['ticks']} ticks at {s['rate_hz']:g} Hz, "
        f"tick compute median {s['tick_compute_median_us']:.0f} us, "
        f"p99 {s['tick_compute_p99_us']:.0f} us)",
        f"moved: {s['path_length_mm']:.2f} mm along the path, net "
        f"[{', '.join(f'{v:+.2f}' for v in s['displacement_mm'])}] mm (x, y, z)",
        f"main axis: {s['main_axis']};  max deviation off it, max orientation change:",
        *precision_lines(s),
        f"motion groups: {s['group_switches']} switches; peak acceleration "
        f"{s['peak_linear_acceleration']:.2f} m/s^2, {s['peak_angular_acceleration']:.2f} rad/s^2",
        f"joints: peak speed {100 * s['peak_joint_speed_ratio']:.0f} % of limit, closest to a "
        f"limit {s['closest_joint_limit_deg']:.1f} deg ({s['closest_joint_limit_joint']}); "
        f"singularity: {s['singularity']} (min sigma {s['min_sigma']:.3f})",
        f"recording: {s['recording']}",
    ]
    if s.get("tool"):
        lines.insert(2, tool_line(s["tool"], s.get("tool_check")))
    robot = (s.get("status") or {}).get("robot") or {}
    if robot.get("late_fraction") is not None:  # a robot whose controller times the answers
        lines.append(
            f"robot: {100 * robot['late_fraction']:.2f} % of the answers late "
            f"({robot.get('late_answers')} later than the command period)"
        )
    if s.get("rerun"):
        lines.append(f"rerun: {s['rerun']['to']}")
    if s.get("waypoints"):
        lines.append(
            f"waypoints: {len(s['waypoints'])} recorded to {s['waypoints_file']} "
            f"({', '.join(s['waypoints'][:8])}{', ...' if len(s['waypoints']) > 8 else ''})"
        )
    return "\n".join(lines)


def tool_line(tool: dict, check: dict | None) -> str:
    """Which tool file was compensated, when it was calibrated, and the check at rest."""
    date = tool.get("calibration_date")
    cal = f"calibrated {date[:19]}" if date else "never calibrated (hg calibrate)"
    if tool.get("bias_date"):
        cal += f", bias {tool['bias_date'][:19]}"
    where = tool.get("file") or "(no file)"
    at_rest = (
        "not checked (--no-tool-check)" if check is None
        else f"{check['force_N']:.2f} N, {check['torque_Nm']:.3f} N·m at rest"
    )
    return f"tool: {tool['name']} ({tool['mass_kg']:g} kg) from {where}; {cal}; {at_rest}"


def precision_lines(s: dict) -> list[str]:
    """The max deviation off the main axis and the max orientation change: one line for the
    true TCP (a simulation's, when the summary has it) and one as the robot reports it."""
    views = []
    if s.get("true_max_cross_deviation_mm") is not None:
        views.append(
            (s["true_label"], s["true_max_cross_deviation_mm"], s["true_max_rotation_deg"])
        )
    views.append(
        (
            s.get("reported_label", "as the robot reports it"),
            s["max_cross_deviation_mm"],
            s["max_rotation_deg"],
        )
    )
    width = max(len(label) for label, _, _ in views) + 1
    return [
        f"  {label + ':':<{width}} "
        + ", ".join(f"{a} {v:.4f} mm" for a, v in cross.items())
        + f";  {rotation:.4f} deg"
        for label, cross, rotation in views
    ]


def write_summary(path: Path, summary: dict) -> None:
    path.write_text(json.dumps(summary, indent=2) + "\n", encoding="utf-8")
