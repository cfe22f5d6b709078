"""Planning the calibration poses in a worker process (hgcli.calibration.planner): the same
plan as in this process, the same errors, and only for a robot whose controller sets the pace."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest

from hgcli import registry, session
from hgcli.calibration import fit, planner, poses
from hgcli.calibration.errors import IllConditionedError, UnreachablePoseError
from hgcli.calibration.run import sets_its_pace
from hgcli.robot_model import read_limits

DATA = Path(__file__).resolve().parent / "data"
HOME = np.deg2rad([0.0, 30.0, 0.0, -90.0, 0.0, 60.0, 0.0])
LIMITS = read_limits()
MARGIN = np.deg2rad(10.0)
TOOL = session.load_tool(str(DATA / "tool_medium.toml"))


def _plan(
    separate: bool, pose_set: poses.PoseFile, strict: bool = False, kind: str = "wrench"
) -> tuple[list[poses.PlannedPose], set[int]]:
    kin = session.make_kinematics(TOOL)
    with planner.PosePlanner(TOOL, None, separate, kin) as plan:
        planned = plan.plan(pose_set, HOME, LIMITS, MARGIN, strict, kind, fit.AcceptanceLimits())
        pids = set() if plan._pool is None else set(plan._pool._processes)  # noqa: SLF001
    return planned, pids


def test_the_worker_plans_what_this_process_plans() -> None:
    here, no_workers = _plan(False, poses.default_pose_file())
    there, workers = _plan(True, poses.default_pose_file())
    assert not no_workers and len(workers) == 1  # the plan ran in another process
    assert [p.label for p in there] == [p.label for p in here]
    np.testing.assert_allclose([p.q for p in there], [p.q for p in here], atol=1e-12)


@pytest.mark.parametrize("separate", [False, True])
def test_errors_come_back_as_they_are_raised(separate: bool) -> None:
    with pytest.raises(UnreachablePoseError, match=r"pose 2 \(far away\).*out of reach") as err:
        _plan(separate, poses.load_pose_file(DATA / "poses_unreachable.toml"), strict=True)
    assert err.value.pose == "pose 2 (far away)"
    with pytest.raises(IllConditionedError, match="condition number"):
        _plan(separate, poses.load_pose_file(DATA / "poses_one_direction.toml"))


def test_only_a_robot_that_sets_its_pace_plans_in_a_worker() -> None:
    assert sets_its_pace(registry.load("robot", "iiwa").__new__(registry.load("robot", "iiwa")))
    assert not sets_its_pace(registry.load("robot", "sim").__new__(registry.load("robot", "sim")))
