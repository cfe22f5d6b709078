"""Planning the pose set in a separate process, while the robot holds.

A robot whose controller sets the pace (an FRI controller: one answer every send period, 1 ms
at the fastest) is answered by its driver's keep-alive thread while the calibration plans its
poses (:meth:`hgcli.api.RobotDriver.hold`). That thread needs the interpreter: a plan computed
in the same process (inverse kinematics, a second of Pinocchio and numpy) takes it for tens of
milliseconds at a time, and on a loaded computer for more than 100 ms (measured on the 2-core
development machine against `hg fri-sim` at 5 ms: gaps of 40-150 ms between two answers, which
a controller rates POOR). Planned in a worker process, the calibrating process only waits, and
the thread answers in time.

The worker is started, and has imported the kinematics, before the robot is opened, so that
the plan itself takes no longer than in-process. Errors of the plan (an unreachable pose, an
ill-conditioned set) come back as the same exception, with the same message.
"""

from __future__ import annotations

import concurrent.futures
import multiprocessing
from pathlib import Path
from typing import Any

import numpy as np

from hgcli.config import ToolConfig
from hgcli.errors import HgError
from hgcli.robot_model import JointLimits

from . import fit, poses
from .errors import UnreachablePoseError

__all__ = ["PosePlanner", "plan_and_check"]

#: The longest a plan may take in the worker [s].
PLAN_TIMEOUT_S = 300.0

_KINEMATICS: dict[str, Any] = {}  # in the worker: the kinematics of (tool, model), built once


def plan_and_check(
    pose_set: poses.PoseFile,
    kinematics: Any,
    q_start: np.ndarray,
    limits: JointLimits,
    margin_rad: float,
    strict: bool,
    kind: str,
    acceptance: fit.AcceptanceLimits,
) -> list[poses.PlannedPose]:
    """Plan every pose to joint positions and judge the set, before the robot moves.

    Raises:
        UnreachablePoseError, IllConditionedError: the set cannot be used.
    """
    from .procedure import jacobian_at_sensor

    planned = poses.plan_poses(pose_set, kinematics, q_start, limits, margin_rad, strict=strict)
    g = np.array([p.gravity_in_sensor for p in planned]).reshape(-1, 3)
    if kind in ("bias", "joint-bias"):
        if not planned:
            raise UnreachablePoseError("bias pose set", "no pose is reachable")
        return planned
    if kind == "joint":
        snaps = [kinematics.compute(p.q) for p in planned]
        fit.check_pose_set(
            g,
            acceptance,
            "joint",
            np.array([jacobian_at_sensor(s) for s in snaps]),
            np.array([s.R_base_sensor for s in snaps]),
        )
    else:
        fit.check_pose_set(g, acceptance)
    return planned


class PosePlanner:
    """Plans in this process, or in a worker process (``separate``), started on entry.

    Args:
        tool: the tool (its sensor and TCP frames).
        model_path: the robot's model file (None: the default arm).
        separate: plan in a worker process.
        kinematics: the kinematics to plan with in this process.
    """

    def __init__(
        self, tool: ToolConfig, model_path: Path | None, separate: bool, kinematics: Any
    ) -> None:
        self.tool_json = tool.model_dump_json()
        self.model_path = model_path
        self.separate = separate
        self.kinematics = kinematics
        self._pool: concurrent.futures.ProcessPoolExecutor | None = None
        self._warm: concurrent.futures.Future[None] | None = None

    def __enter__(self) -> PosePlanner:
        if self.separate:
            self._pool = concurrent.futures.ProcessPoolExecutor(
                max_workers=1, mp_context=multiprocessing.get_context("spawn")
            )
            self._warm = self._pool.submit(_warm_up, self.tool_json, self.model_path)
        return self

    def __exit__(self, *exc: object) -> None:
        if self._pool is not None:
            self._pool.shutdown(wait=True, cancel_futures=True)
            self._pool = None

    def plan(
        self,
        pose_set: poses.PoseFile,
        q_start: np.ndarray,
        limits: JointLimits,
        margin_rad: float,
        strict: bool,
        kind: str,
        acceptance: fit.AcceptanceLimits,
    ) -> list[poses.PlannedPose]:
        """:func:`plan_and_check`, here or in the worker (the caller's thread sleeps)."""
        if self._pool is None:
            return plan_and_check(
                pose_set, self.kinematics, q_start, limits, margin_rad, strict, kind, acceptance
            )
        assert self._warm is not None
        self._warm.result(timeout=PLAN_TIMEOUT_S)
        future = self._pool.submit(
            _plan_in_worker,
            self.tool_json,
            self.model_path,
            pose_set,
            np.asarray(q_start, dtype=float),
            limits,
            margin_rad,
            strict,
            kind,
            acceptance,
        )
        outcome, value = future.result(timeout=PLAN_TIMEOUT_S)
        if outcome == "error":
            raise _rebuild(value)
        return value  # type: ignore[no-any-return]


def _kinematics(tool_json: str, model_path: Path | None) -> Any:
    key = f"{tool_json}|{model_path}"
    if key not in _KINEMATICS:
        from hgcli import session

        _KINEMATICS[key] = session.make_kinematics(
            ToolConfig.model_validate_json(tool_json), model_path
        )
    return _KINEMATICS[key]


def _warm_up(tool_json: str, model_path: Path | None) -> None:
    _kinematics(tool_json, model_path)


def _plan_in_worker(tool_json: str, model_path: Path | None, *args: Any) -> tuple[str, Any]:
    try:
        return "ok", plan_and_check(args[0], _kinematics(tool_json, model_path), *args[1:])
    except HgError as err:  # sent back by its parts: an HgError's __init__ takes its fields
        return "error", (type(err), err.args, dict(vars(err)))


def _rebuild(parts: tuple[type[HgError], tuple[Any, ...], dict[str, Any]]) -> HgError:
    cls, args, fields = parts
    err = cls.__new__(cls)
    Exception.__init__(err, *args)
    vars(err).update(fields)
    return err
