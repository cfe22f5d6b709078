"""Running `hg calibrate` as a library call: plan, check, move and sample, fit, write.

Order matters for safety and for "nothing written": the pose set is planned and judged with the
robot open but before it moves (it holds where it is meanwhile; an unreachable or
ill-conditioned set refuses without a motion); the fit runs after the robot is closed; the
run folder, the report and the tool file are written only after every check passed, the tool
file atomically.
"""

from __future__ import annotations

import contextlib
import datetime as _dt
import json
import logging
import os
import sys
from collections.abc import Iterator
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any, Literal

import numpy as np

from hgcli import loop, session
from hgcli.config import ToolConfig
from hgcli.core import payload
from hgcli.errors import ConfigError
from hgcli.plugin_api import PluginContext, RobotDriver
from hgcli.runlock import RunLock

from . import fit, planner, poses, procedure, report, toolfile
from .errors import CalibrationError

log = logging.getLogger(__name__)

ModelChoice = Literal["auto", "wrench", "joint"]


@dataclass
class CalibrateRequest:
    """Everything `hg calibrate` was asked.

    Attributes:
        robot, wrench: plugin names.
        tool: the tool as the user believes it (its sensor pose, TCP and grip are used; mass
            and centre of mass are what is identified, or known with ``bias_only``).
        out: the run folder for report.json, report.txt (and tool.toml unless ``output``);
            created only after a successful fit.
        output: where the tool file goes (replaced atomically); default ``out/tool.toml``.
        pose_file: the user's pose set, or None for the default set.
        bias_only: re-estimate f0 and tau0 only.
        model: ``wrench`` (10-parameter model of F/T readings), ``joint`` (joint-space model of
            external joint torques), ``auto``: joint for the ``joint-torque`` source.
        margin_deg: required distance of every joint from its limits at every pose [deg].
        scenario: a simulated operator (sim only), e.g. to show a touched tool being refused.
        progress: told the planned robot time done, in all, and the phase.
        on_measured: told every pose measured so far, after each (the status line).
        viz: the rerun view (``hgcli.viz.calibration.CalibrationViz``) or None; the caller
            opens and closes it.
    """

    robot: str
    wrench: str
    tool: ToolConfig
    out: Path
    output: Path | None = None
    pose_file: Path | None = None
    bias_only: bool = False
    model: ModelChoice = "auto"
    robot_options: dict[str, Any] = field(default_factory=dict)
    wrench_options: dict[str, Any] = field(default_factory=dict)
    seed: int = 0
    period: float = 0.001
    margin_deg: float = 10.0
    scenario: Path | None = None
    motion: procedure.MotionSettings = field(default_factory=procedure.MotionSettings)
    limits: fit.AcceptanceLimits = field(default_factory=fit.AcceptanceLimits)
    progress: procedure.ProgressFn | None = None
    on_measured: procedure.MeasuredFn | None = None
    viz: Any = None
    joint_names: tuple[str, ...] = ()  # set from the robot's model when it is opened
    plan_in_worker: bool | None = None  # None: when the robot sets its pace (sets_its_pace)


@dataclass(frozen=True)
class CalibrationOutcome:
    """A successful calibration.

    Attributes:
        tool: the calibrated tool (as written).
        tool_file: where it was written.
        report: the report dict (also in ``run_dir/report.json``).
        text: the printed report.
        run_dir: the run folder.
    """

    tool: ToolConfig
    tool_file: Path
    report: dict[str, Any]
    text: str
    run_dir: Path


def sets_its_pace(robot: RobotDriver) -> bool:
    """Whether the robot's controller sets the pace (:meth:`RobotDriver.probe_period` is its
    own: an FRI controller), so that its driver answers from a thread while the robot holds;
    the poses are then planned in a worker process (:mod:`hgcli.calibration.planner`)."""
    return getattr(type(robot).probe_period, "__func__", None) is not getattr(
        RobotDriver.probe_period, "__func__", None)


def model_for(req: CalibrateRequest) -> Literal["wrench", "joint", "bias", "joint-bias"]:
    if req.bias_only:
        joint = req.model == "joint" or (req.model == "auto" and req.wrench == "joint-torque")
        return "joint-bias" if joint else "bias"
    if req.model == "auto":
        return "joint" if req.wrench == "joint-torque" else "wrench"
    return req.model


def run_calibrate(req: CalibrateRequest) -> CalibrationOutcome:
    """Calibrate; raises a :class:`~hgcli.calibration.errors.CalibrationError` (or another
    :class:`~hgcli.errors.HgError`) with nothing written when anything is wrong.

    The run folder is held for the whole calibration (``hgcli.runlock``): a second calibration
    into the same folder is refused, before anything moves, with one line naming the first
    (:class:`~hgcli.runlock.RunFolderBusyError`). A folder made only for the lock is removed
    again when nothing was written into it."""
    _check_writable(req.out)
    if req.output is not None:
        _check_writable(req.output.parent, req.output)
    made = not req.out.exists()
    try:
        with RunLock(req.out, "calibrate"):
            return _calibrate(req)
    finally:
        if made:
            with contextlib.suppress(OSError):
                req.out.rmdir()  # only when empty: a refused calibration leaves no folder


def _calibrate(req: CalibrateRequest) -> CalibrationOutcome:
    kind = model_for(req)
    pose_set = (poses.load_pose_file(req.pose_file) if req.pose_file is not None
                else poses.bias_pose_file() if kind in ("bias", "joint-bias")
                else poses.default_pose_file())
    context = PluginContext(tool=req.tool, period=req.period, seed=req.seed,
                            scenario=req.scenario, output_dir=None)
    plugins = session.make_plugins(req.robot, req.wrench, context, req.robot_options,
                                   req.wrench_options)
    robot, source = plugins.robot, plugins.source
    kinematics = session.make_kinematics(req.tool, robot.model_path)
    limits = session.joint_limits(robot)
    req.joint_names = robot.robot_model.joint_names
    separate = req.plan_in_worker if req.plan_in_worker is not None else sets_its_pace(robot)
    with planner.PosePlanner(req.tool, robot.model_path, separate, kinematics) as plan, \
            loop.frozen_heap(), robot, source:
        source.bind(robot)
        state = robot.read()
        q_start = state.q if state.q_commanded is None else state.q_commanded
        # The robot holds where it is while the poses are planned and checked (a second or
        # so; RobotDriver.hold: a real robot's driver keeps it there until the next command,
        # from a thread: the plan runs in a worker process then, and the short switch
        # interval keeps that thread answering meanwhile).
        robot.hold(q_start)
        with _switch_interval(PLANNING_SWITCH_INTERVAL_S):
            planned = plan.plan(pose_set, q_start, limits, np.deg2rad(req.margin_deg),
                                req.pose_file is not None, kind, req.limits)
        if req.viz is not None:
            req.viz.pose_set(np.array([p.q for p in planned]), [p.label for p in planned])
        measurements = procedure.measure(robot, source, kinematics, planned, limits, req.period,
                                         req.motion, req.progress, req.viz,
                                         on_measured=req.on_measured)
        status = {"robot": robot.status(), "wrench": source.status()}
    tool, estimate = _fit(kind, measurements, req)
    rep = _report(req, kind, estimate, measurements, status)
    tool = tool.model_copy(update={"calibration": _calibration_record(tool, kind, rep)})
    destination = req.output if req.output is not None else req.out / "tool.toml"
    rep["tool_file"] = str(destination)
    rep["report_file"] = str(req.out / "report.json")
    text = report.format_report(rep)
    _write(req, tool, destination, rep, text)
    if req.viz is not None:
        if kind in ("wrench", "bias"):
            res = np.array([m.wrench_mean for m in measurements]) - payload.tool_wrench_in_sensor(
                np.array([m.gravity_in_sensor for m in measurements]), tool.mass,
                np.asarray(tool.com), np.asarray(tool.force_bias), np.asarray(tool.torque_bias))
            req.viz.residuals(res[:, :3], res[:, 3:])
        req.viz.report("```\n" + text + "\n```")
    return CalibrationOutcome(tool, destination, rep, text, req.out)


#: The interpreter's switch interval while the robot holds and the poses are planned [s]: the
#: driver's keep-alive thread (an FRI client answering every send period, 1 ms at the fastest)
#: gets the interpreter at least this often from pure Python code. Measured on the loaded
#: 2-core development machine: the longest gap while planning the default set was 35 ms with
#: Python's default 5 ms, 6 ms with 0.5 ms.
PLANNING_SWITCH_INTERVAL_S = 0.0005


@contextlib.contextmanager
def _switch_interval(seconds: float) -> Iterator[None]:
    before = sys.getswitchinterval()
    sys.setswitchinterval(min(before, seconds))
    try:
        yield
    finally:
        sys.setswitchinterval(before)


IDENTIFIED = {"wrench": "mass, com, force_bias, torque_bias",
              "joint": "mass, com, joint_torque_bias", "bias": "force_bias, torque_bias",
              "joint-bias": "joint_torque_bias"}


def _report(req: CalibrateRequest, kind: str, estimate: report.Estimate,
            measurements: list[procedure.PoseMeasurement],
            status: dict[str, Any]) -> dict[str, Any]:
    """The report dict (report.json) of a successful fit."""
    coverage = payload.gravity_coverage(np.array([m.gravity_in_sensor for m in measurements]))
    return {
        "command": "calibrate",
        "created": _dt.datetime.now(_dt.UTC).isoformat(),
        "model": kind, "robot": req.robot, "wrench": req.wrench, "tool_name": req.tool.name,
        "pose_file": str(req.pose_file) if req.pose_file else None, "seed": req.seed,
        "estimate": report.estimate_dict(estimate, req.joint_names),
        "coverage": {"distinct": coverage.distinct, "missing": list(coverage.missing)},
        "poses": report.pose_dicts(measurements),
        "settings": {"motion": vars(req.motion), "margin_deg": req.margin_deg},
        "limits": vars(req.limits), "status": status,
    }


def _check_writable(folder: Path, named: Path | None = None) -> None:
    """Refuse, before anything moves, a folder that cannot be made or written in."""
    existing = folder
    while not existing.exists() and existing != existing.parent:
        existing = existing.parent
    if not existing.is_dir() or not os.access(existing, os.W_OK):
        raise ConfigError(str(named or folder), [f"{existing} is not a writable folder"])


def _write(req: CalibrateRequest, tool: ToolConfig, destination: Path, rep: dict[str, Any],
           text: str) -> None:
    """The tool file (atomically), then the report (a run folder made for this calibration is
    removed again by :func:`run_calibrate` if the tool file cannot be written)."""
    req.out.mkdir(parents=True, exist_ok=True)
    destination.parent.mkdir(parents=True, exist_ok=True)
    header = (f"Tool file written by `hg calibrate` on {rep['created'][:19]} UTC "
              f"({rep['model']} model, {len(rep['poses'])} poses, wrench source {req.wrench}).\n"
              f"Identified: {IDENTIFIED[rep['model']]}; see [calibration] and "
              f"{rep['report_file']}.")
    toolfile.write_tool_file(tool, destination, header)
    (req.out / "report.json").write_text(json.dumps(rep, indent=2, default=str) + "\n",
                                         encoding="utf-8")
    (req.out / "report.txt").write_text(text + "\n", encoding="utf-8")


def _fit(kind: str, measurements: list[procedure.PoseMeasurement],
         req: CalibrateRequest) -> tuple[ToolConfig, report.Estimate]:
    if kind == "bias":
        bias = fit.fit_bias(measurements, req.tool.mass, np.asarray(req.tool.com), req.limits)
        return req.tool.model_copy(update={"force_bias": bias.force_bias.tolist(),
                                           "torque_bias": bias.torque_bias.tolist()}), bias
    if kind == "joint-bias":
        offsets = fit.fit_joint_bias(measurements, req.tool.mass, np.asarray(req.tool.com),
                                     req.limits, req.joint_names)
        return req.tool.model_copy(
            update={"joint_torque_bias": offsets.joint_offsets.tolist()}), offsets
    if kind == "joint":
        joint = fit.fit_joint(measurements, req.limits, req.joint_names)
        est: report.Estimate = joint
        update: dict[str, Any] = {"mass": joint.mass, "com": joint.com_in_sensor.tolist(),
                                  "joint_torque_bias": joint.joint_offsets.tolist()}
    else:
        wrench = fit.fit_wrench(measurements, req.limits)
        est = wrench
        update = {"mass": wrench.mass, "com": wrench.com_in_sensor.tolist(),
                  "force_bias": wrench.force_bias.tolist(),
                  "torque_bias": wrench.torque_bias.tolist()}
    if not update["mass"] > 0.0:
        raise CalibrationError(f"the fitted mass {update['mass']:.4g} kg is not positive: the "
                               "sensor sign or the mounting is wrong; nothing was written")
    return req.tool.model_copy(update=update), est


def _calibration_record(tool: ToolConfig, kind: str, rep: dict[str, Any]) -> dict[str, Any]:
    """The [calibration] table of the tool file: when, how, and how well."""
    e = rep["estimate"]
    record: dict[str, Any] = dict(tool.calibration or {})
    common = {"robot": rep["robot"], "wrench": rep["wrench"], "poses": e["poses"]}
    if kind == "bias":
        record.update(bias_date=rep["created"], bias_poses=e["poses"],
                      force_bias_std=e["force_bias_std_N"], torque_bias_std=e["torque_bias_std_Nm"])
        return record
    if kind == "joint-bias":
        record.update(bias_date=rep["created"], bias_poses=e["poses"],
                      joint_torque_bias_std=e["joint_offsets_std_Nm"])
        return record
    record = {"date": rep["created"], "model": kind, **common, "mass_std": e["mass_std_kg"],
              "com_std": e["com_std_m"], "condition_number": e["condition_number"],
              "residual_rms": list(e["residual_rms"].values())}
    if kind == "wrench":
        record.update(force_bias_std=e["force_bias_std_N"], torque_bias_std=e["torque_bias_std_Nm"])
    else:
        record.update(joint_torque_bias_std=e["joint_offsets_std_Nm"])
    return record


__all__ = ["CalibrateRequest", "CalibrationOutcome", "model_for", "run_calibrate"]
