"""Running `hg guide` as a library call: assemble, run the loop, record, summarize."""

from __future__ import annotations

import contextlib
import datetime as _dt
import json
import logging
import os
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np

from hgcli import interrupts, loop, session, toolguard
from hgcli.config import GuideConfig, ToolConfig
from hgcli.core import controller, pathstats
from hgcli.errors import RecordingError
from hgcli.plugin_api import PluginContext, RobotState
from hgcli.recording import CHUNK_ROWS, TRUE_TCP_COLUMNS, RecordingReader
from hgcli.runlock import RunLock
from hgcli.sinks import RecordingSink

log = logging.getLogger(__name__)


@dataclass
class GuideRequest:
    robot: str
    wrench: str
    tool: ToolConfig
    guide: GuideConfig
    out: Path
    scenario: Path | None = None
    duration: float | None = None
    robot_options: dict[str, Any] = field(default_factory=dict)
    wrench_options: dict[str, Any] = field(default_factory=dict)
    seed: int = 0
    extra_sinks: list[loop.Sink] = field(default_factory=list)
    waypoints: Path | None = None  # teach: the waypoints file (None: no teaching)
    dwell: float | None = None  # teach: record after the tool rested this long [s]
    keys: bool = False  # teach: Enter or space in the terminal records a pose
    rerun: Any = None  # hgcli.viz.options.RerunOptions, or None for no live view
    tool_path: Path | None = None  # the tool file ``tool`` was read from (summary, recording)
    tool_check: bool = True  # hold still and check the tool before guiding (hgcli.toolguard)
    status: Any = None  # a terminal stream for the live status line (hgcli.status), or None


def calibrate_command(robot: str, wrench: str) -> str:
    """The `hg calibrate` command line for the run's robot and wrench source (what the tool
    check's advice names)."""
    return ("hg calibrate" + (f" --robot {robot}" if robot != "sim" else "")
            + (f" --wrench {wrench}" if wrench != "ft" else ""))


def run_guide(req: GuideRequest) -> dict[str, Any]:
    """:func:`_run_guide` holding the run folder (``hgcli.runlock``): a second run into the
    same ``--out`` is refused with one line naming the first.

    A Ctrl-C or SIGTERM after the control loop ended is taken once the summary is written
    (:mod:`hgcli.interrupts`): it raises KeyboardInterrupt then."""
    with RunLock(req.out, "guide"):
        try:
            summary = _run_guide(req)
        except BaseException:
            interrupts.release(deliver=False)  # the error in flight is the one to report
            raise
        interrupts.release()
        return summary


def _run_guide(req: GuideRequest) -> dict[str, Any]:
    """Run hand-guiding; returns the summary (also written to ``summary.json``).

    With ``req.tool_check``, the robot first holds its start pose for
    :data:`hgcli.toolguard.PRE_CHECK_S` and the compensated wrench at rest is checked; nothing
    is written before that check passes.

    Raises:
        ToolMismatchError: the tool check refused to start.
    """
    context = PluginContext(
        tool=req.tool,
        period=1.0 / req.guide.rate_hz,
        seed=req.seed,
        scenario=req.scenario,
        output_dir=req.out,
        engine=req.guide.engine,
    )
    plugins = session.make_plugins(
        req.robot, req.wrench, context, req.robot_options, req.wrench_options
    )
    robot, source = plugins.robot, plugins.source
    kinematics = session.make_kinematics(req.tool, robot.model_path)
    model = robot.robot_model
    params = session.control_params(req.guide, req.tool, model.limits)
    meta = {
        "command": "guide",
        "created": _dt.datetime.now(_dt.UTC).isoformat(),
        "robot": req.robot,
        "wrench": req.wrench,
        "scenario": req.scenario,
        "seed": req.seed,
        "rate_hz": req.guide.rate_hz,
        "robot_model": str(model.path),
        "joints": list(model.joint_names),
        "tool": req.tool.model_dump(),
        "tool_file": None if req.tool_path is None else str(req.tool_path),
        "guide": req.guide.model_dump(),
        "robot_options": req.robot_options,
        "wrench_options": req.wrench_options,
    }
    recording_path = req.out / "recording.csv"
    tool_info = toolguard.tool_record(req.tool, meta["tool_file"])
    unattended = toolguard.UnattendedSink(req.guide, req.tool)
    sinks: list[loop.Sink] = []
    teach = None
    rerun_sink = None

    def open_sinks() -> None:
        nonlocal teach, rerun_sink
        sinks.extend([RecordingSink(recording_path, meta, model.n_joints), unattended,
                      *req.extra_sinks])
        teach, rerun_sink = _teach_and_rerun(req, recording_path, model.path, sinks)

    t0: list[float] = []  # robot time of the run's first tick (after the tool check) [s]

    def should_stop(state: RobotState) -> str | None:
        t0 or t0.append(state.time)
        if req.duration is not None and state.time - t0[0] >= req.duration:
            return f"duration {req.duration:g} s reached"
        return unattended.reason or robot.finished

    wd = req.guide.watchdog
    watchdog = loop.Watchdog(
        wd.stale_wrench_s, wd.stale_state_ticks, wd.max_hand_force, wd.max_hand_torque,
        wd.max_following_error_mm * 1e-3,
    )
    joints = session.joint_estimate(req.guide, robot, model.limits)
    alpha = loop.low_pass_factor(req.guide.wrench_cutoff_hz, 1.0 / req.guide.rate_hz)
    check = None
    try:
        with loop.frozen_heap(), robot, source, loop.sigterm_stops():
            def make_law() -> loop.ControlLaw:
                return loop.ControlLaw(kinematics, params, req.guide.hold.feedback, alpha)

            if req.tool_check:
                check = toolguard.pre_check(
                    robot, source, kinematics, make_law, req.guide, watchdog, joints,
                    calibrate=calibrate_command(req.robot, req.wrench),
                )
                if not check.ok:
                    raise toolguard.ToolMismatchError(tool_info["file"] or req.tool.name, check)
            open_sinks()
            outcome = loop.run(robot, source, kinematics, make_law(), sinks, should_stop,
                               watchdog, joints=joints, then_hold=True)
            if unattended.reason and outcome.reason == unattended.reason:
                outcome.ok = False  # a stop for safety, not an end
                if outcome.last is not None and outcome.last.q_command is not None:
                    robot.hold(outcome.last.q_command)
            status = {"robot": robot.status(), "wrench": source.status()}
        # how closing left each peer (a driver may wind its session down in _close)
        status["ended_cleanly"] = {"robot": robot.ended_cleanly, "wrench": source.ended_cleanly}
    finally:
        unwritten = _close_sinks(sinks)  # a full disk at the last flush: the run fails with it
    if unwritten:
        outcome.ok = False
        outcome.reason = "; ".join([outcome.reason, *unwritten])
    summary = summarize_run(recording_path, outcome, req.guide.rate_hz, params)
    summary["robot_model"] = model.name
    summary["status"] = status
    summary["tool"] = tool_info
    summary["tool_check"] = None if check is None else {
        "ok": check.ok, "force_N": check.force_N, "torque_Nm": check.torque_Nm,
        "force_limit_N": check.force_limit_N, "torque_limit_Nm": check.torque_limit_Nm,
        "force_noise_N": check.force_noise_N, "torque_noise_Nm": check.torque_noise_Nm,
    }
    if teach is not None:
        summary["waypoints_file"] = str(req.waypoints)
        summary["waypoints"] = teach.names
    if rerun_sink is not None:
        summary["rerun"] = rerun_sink.summary()
    unwritten_summary = _write_summary(req.out / "summary.json", summary)
    if unwritten_summary is not None:  # printed, and the run fails: exit 1, not a traceback
        summary["ok"] = False
        summary["reason"] = f"{summary['reason']}; {unwritten_summary}"
    return summary


def _close_sinks(sinks: list[loop.Sink]) -> list[str]:
    """Close every sink; returns why closing failed to write (a full disk at the last flush),
    one line each. The files keep what was written before (``RecordingWriter``)."""
    errors = []
    for s in sinks:
        try:
            s.close()
        except RecordingError as err:
            log.error("recording: %s", err)
            errors.append(f"recording: {err}")
        except OSError as err:
            log.error("closing %s: %s", type(s).__name__, err)
            errors.append(_cannot_write(err))
    return errors


def _cannot_write(err: OSError) -> str:
    where = f"{err.filename}: " if err.filename else ""
    return f"{where}cannot write: {err.strerror or err}"


def _write_summary(path: Path, summary: dict[str, Any]) -> str | None:
    """Write ``summary.json`` whole or not at all: into a temporary file, renamed over ``path``.

    Returns None, or why it could not be written (``OSError``, a full disk), as one line; a
    partly written temporary file is removed, so no torn ``summary.json`` is left.
    """
    tmp = path.with_name(path.name + ".tmp")
    try:
        tmp.write_text(json.dumps(summary, indent=2, default=str) + "\n", encoding="utf-8")
        os.replace(tmp, path)
    except OSError as err:
        log.error("%s: %s", path, err)
        with contextlib.suppress(OSError):
            tmp.unlink()
        return f"{path}: cannot write: {err.strerror or err}"
    return None


def _teach_and_rerun(
    req: GuideRequest, recording_path: Path, model_path: Path, sinks: list[loop.Sink]
) -> tuple[Any, Any]:
    """Open the teaching and the live-view sinks the request asks for, appended to ``sinks``."""
    teach = None
    if req.waypoints is not None:
        from hgcli.teach import KeyTrigger, TeachSink

        teach = TeachSink(
            req.waypoints,
            name=f"taught in {req.out}",
            recording=recording_path,
            dwell=req.dwell,
            keys=KeyTrigger().start() if req.keys else None,
            mode=req.guide.mode,
        )
        sinks.append(teach)
    if req.status is not None:
        from hgcli.status import StatusLine

        keys = "Enter/space: record a waypoint  Ctrl-C: stop" if req.keys else "Ctrl-C: stop"
        status = StatusLine(req.status, 1.0 / req.guide.rate_hz, keys)
        if teach is not None:
            teach.on_record = lambda wp: status.note(
                f"recorded {wp.name} at t = {wp.time:.3f} s: "
                f"[{', '.join(f'{1e3 * v:+.2f}' for v in wp.position)}] mm"
            )
        sinks.append(status)

    rerun_sink = None
    if req.rerun is not None and req.rerun.enabled:
        from hgcli.viz.sink import open_sink

        rerun_sink = open_sink(
            req.rerun, req.out, req.tool, f"guide {req.out.name}", model_path=model_path
        )
        if rerun_sink is not None:
            sinks.append(rerun_sink)
    return teach, rerun_sink


#: The two views of the TCP in the summary, as printed (``hg guide``) and in ``summary.json``.
TRUE_LABEL = "true (simulation)"
REPORTED_LABEL = "as the robot reports it"


def summarize_run(
    recording_path: Path,
    outcome: loop.RunOutcome,
    rate_hz: float,
    params: controller.ControlParams,
    chunk_rows: int = CHUNK_ROWS,
) -> dict[str, Any]:
    """The run's summary from its recording (``summary.json``, printed by
    :func:`hgcli.cli.guide.format_summary`).

    The cross-axis deviation and the orientation change are measured on the TCP as the robot
    reports it (``max_cross_deviation_mm``, ``max_rotation_deg``) and, when the recording has a
    simulator's truth, on the true TCP (``true_max_cross_deviation_mm``,
    ``true_max_rotation_deg``; None without truth), along the same main axis.

    It streams over the recording, ``chunk_rows`` rows at a time (:class:`RecordingReader`,
    :class:`pathstats.PathAccumulator`, :class:`pathstats.MotionAccumulator`), keeping about
    24 bytes a row (before: the whole file, read as text, about 6.8 kB a row at its peak),
    then reads again only the lines of the rows whose orientation it needs; the numbers are
    those of :func:`pathstats.summarize` and :func:`pathstats.motion_stats` over the whole
    recording.
    """
    reported, true = pathstats.PathAccumulator(), pathstats.PathAccumulator()
    motion = pathstats.MotionAccumulator(params.ik.q_min, params.ik.q_max, params.ik.qdot_max)
    compute_parts: list[np.ndarray] = []
    with RecordingReader(recording_path) as reader:
        joint_names = reader.joint_names
        cols = _SummaryColumns(reader, len(joint_names))
        has_truth = cols.true_pose is not None  # every row holds the true TCP pose
        for chunk in reader.chunks(chunk_rows):
            t = chunk[:, cols.t]
            reported.update(t, chunk[:, cols.tcp_p], chunk[:, cols.tcp_q])
            motion.update(
                t,
                chunk[:, cols.q_cmd],
                chunk[:, cols.twist],
                chunk[:, cols.axis],
                chunk[:, cols.rotation],
                chunk[:, cols.sigma],
            )
            compute_parts.append(chunk[:, cols.compute].copy())  # not a view of the chunk
            if has_truth:
                pose = chunk[:, cols.true_pose]
                has_truth = bool(np.all(np.isfinite(pose)))
                true.update(t, pose[:, :3], pose[:, 3:])
        # every row was one line of the body (no comment lines): the second pass reads lines
        parse_all = reader.rows_read != reader.lines_parsed
    has_truth = has_truth and reported.rows > 0
    # a second pass for the few rows whose orientation the summary reads (one in N // 2000)
    with RecordingReader(recording_path) as again:
        rows = again.rows_at(reported.rotation_rows(), parse_all=parse_all)
    ps = reported.result(rows[:, cols.tcp_q])
    true_ps = (
        true.result(rows[:, cols.true_pose[3:]], main_axis=ps.main_axis)
        if has_truth and cols.true_pose is not None
        else None
    )
    ms = motion.result()
    near = ms.min_sigma < params.ik.sigma_threshold
    compute = np.concatenate(compute_parts) if reported.rows else np.zeros(1)
    axes = "xyz"

    def cross_mm(summary: pathstats.PathSummary) -> dict[str, float]:
        return {
            axes[i]: float(summary.max_cross_deviation[i] * 1e3)
            for i in range(3)
            if i != ps.main_axis
        }

    return {
        "ok": outcome.ok,
        "reason": outcome.reason,
        "interrupted": outcome.interrupted,
        "run_dir": str(recording_path.parent),
        "recording": str(recording_path),
        # interrupted: the rows recorded (a signal deferred to the end of a block write is
        # raised in the tick the block completed, before the loop counted it)
        "ticks": reported.rows if outcome.interrupted else outcome.ticks,
        "rate_hz": rate_hz,
        "duration_s": ps.duration,
        "path_length_mm": ps.path_length * 1e3,
        "displacement_mm": (ps.displacement * 1e3).tolist(),
        "main_axis": axes[ps.main_axis],
        "truth": true_ps is not None,
        "true_label": TRUE_LABEL,
        "reported_label": REPORTED_LABEL,
        "max_cross_deviation_mm": cross_mm(ps),
        "max_rotation_deg": float(np.degrees(ps.max_rotation)),
        "true_max_cross_deviation_mm": None if true_ps is None else cross_mm(true_ps),
        "true_max_rotation_deg": (
            None if true_ps is None else float(np.degrees(true_ps.max_rotation))
        ),
        "tick_compute_median_us": float(np.median(compute) * 1e6),
        "tick_compute_p99_us": float(np.percentile(compute, 99) * 1e6),
        "events": outcome.events,
        "group_switches": ms.group_switches,
        "peak_linear_acceleration": ms.peak_linear_acceleration,
        "peak_angular_acceleration": ms.peak_angular_acceleration,
        "peak_joint_speed_ratio": ms.peak_joint_speed_ratio,
        "closest_joint_limit_deg": float(np.degrees(ms.closest_limit)),
        "closest_joint_limit_joint": joint_names[ms.closest_limit_joint],
        "min_sigma": ms.min_sigma,
        "singularity": "near (damped)" if near else "clear",
    }


class _SummaryColumns:
    """The positions of the columns the summary reads (a missing one: RecordingError)."""

    def __init__(self, reader: RecordingReader, n_joints: int) -> None:
        joints = [str(i) for i in range(1, n_joints + 1)]
        (self.t,) = reader.index(["t"])
        (self.compute,) = reader.index(["tick_compute"])
        self.tcp_p = reader.index([f"tcp_{c}" for c in ("x", "y", "z")])
        self.tcp_q = reader.index([f"tcp_{c}" for c in ("qw", "qx", "qy", "qz")])
        self.q_cmd = reader.index([f"q_cmd_{j}" for j in joints])
        self.twist = reader.index(["vx", "vy", "vz", "wx", "wy", "wz"])
        (self.axis,) = reader.index(["axis"])
        (self.rotation,) = reader.index(["rotation"])
        (self.sigma,) = reader.index(["sigma_min"])
        has_truth = all(c in reader.columns for c in TRUE_TCP_COLUMNS)
        self.true_pose = reader.index(TRUE_TCP_COLUMNS) if has_truth else None
