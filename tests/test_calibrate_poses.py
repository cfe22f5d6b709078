"""Calibration pose sets: the default spread, pose files, inverse kinematics and joint margins,
all checked before the robot moves."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest

from hgcli.calibration import fit, poses
from hgcli.calibration.errors import IllConditionedError, UnreachablePoseError
from hgcli.calibration.reach import margin_problem, solve_flange_pose
from hgcli.config import ToolConfig
from hgcli.core import payload
from hgcli.core.compensation import STANDARD_GRAVITY
from hgcli.errors import ConfigError
from hgcli.kinematics import Kinematics
from hgcli.robot_model import read_limits

DATA = Path(__file__).resolve().parent / "data"
HOME = np.deg2rad([0.0, 30.0, 0.0, -90.0, 0.0, 60.0, 0.0])
LIMITS = read_limits()
MARGIN = np.deg2rad(10.0)


def kinematics_for(rpy_deg: list[float]) -> Kinematics:
    tool = ToolConfig(mass=1.0, com=[0, 0, 0.05], sensor={"position": [0, 0, 0.02],
                                                          "rpy_deg": rpy_deg})
    return Kinematics(T_flange_tcp=tool.tcp.matrix(), T_flange_sensor=tool.sensor.matrix())


@pytest.fixture(scope="module")
def planned_default() -> tuple[Kinematics, list[poses.PlannedPose]]:
    kin = kinematics_for([0.0, 0.0, 30.0])
    return kin, poses.plan_poses(poses.default_pose_file(), kin, HOME, LIMITS, MARGIN, strict=False)


def test_default_set_spreads_gravity_over_the_sphere() -> None:
    pose_file = poses.default_pose_file()
    assert len(pose_file.pose) == 12
    g = np.array([p.gravity for p in pose_file.pose])
    cov = payload.gravity_coverage(g)
    assert cov.distinct == 12 and cov.missing == ()
    assert payload.column_scaled_condition(payload.stack_wrench_regressor(9.81 * g)) < 2.0


def test_default_set_is_reachable_with_margin_and_gives_the_asked_gravity(planned_default) -> None:
    kin, planned = planned_default
    asked = {p.name: np.array(p.gravity) for p in poses.default_pose_file().pose}
    assert len(planned) == 12
    for p in planned:
        assert p.margin >= MARGIN - 1e-9
        assert margin_problem(p.q, LIMITS, MARGIN) is None
        # The sensor frame (turned 30 deg on the flange) sees gravity where it was asked.
        R = kin.compute(p.q).R_base_sensor
        g = R.T @ STANDARD_GRAVITY
        np.testing.assert_allclose(g, p.gravity_in_sensor, atol=1e-9)
        name = p.label.split("(", 1)[1].rstrip(")")
        u = asked[name] / np.linalg.norm(asked[name])
        assert np.degrees(np.arccos(np.clip(np.dot(u, g / 9.81), -1, 1))) < 0.01
        # And the flange stays at the working position.
        np.testing.assert_allclose(kin.flange(p.q)[0][:3, 3], kin.flange(HOME)[0][:3, 3],
                                   atol=1e-5)


def test_default_set_passes_the_checks_for_both_models(planned_default) -> None:
    kin, planned = planned_default
    g = np.array([p.gravity_in_sensor for p in planned])
    limits = fit.AcceptanceLimits()
    fit.check_pose_set(g, limits)
    from hgcli.calibration.procedure import jacobian_at_sensor

    snaps = [kin.compute(p.q) for p in planned]
    fit.check_pose_set(g, limits, "joint", np.array([jacobian_at_sensor(s) for s in snaps]),
                       np.array([s.R_base_sensor for s in snaps]))


def test_unreachable_pose_in_a_file_is_named() -> None:
    kin = kinematics_for([0.0, 0.0, 0.0])
    pose_file = poses.load_pose_file(DATA / "poses_unreachable.toml")
    with pytest.raises(UnreachablePoseError, match=r"pose 2 \(far away\).*out of reach") as err:
        poses.plan_poses(pose_file, kin, HOME, LIMITS, MARGIN)
    assert err.value.pose == "pose 2 (far away)"
    assert "\n" not in str(err.value)


def test_joint_pose_near_a_limit_is_refused_naming_the_joint() -> None:
    kin = kinematics_for([0.0, 0.0, 0.0])
    pose_file = poses.PoseFile(pose=[poses.PoseEntry(q_deg=[0, 30, 0, -90, 0, 115, 0])])
    with pytest.raises(UnreachablePoseError, match=r"pose 1: joint A6 at 115.0 deg is 5.0 deg "
                                                   r"from its limit \(margin 10 deg"):
        poses.plan_poses(pose_file, kin, HOME, LIMITS, MARGIN)


def test_one_direction_file_is_refused_before_moving() -> None:
    kin = kinematics_for([0.0, 0.0, 0.0])
    planned = poses.plan_poses(poses.load_pose_file(DATA / "poses_one_direction.toml"), kin, HOME,
                               LIMITS, MARGIN)
    g = np.array([p.gravity_in_sensor for p in planned])
    with pytest.raises(IllConditionedError, match="only 1 distinct gravity direction") as err:
        fit.check_pose_set(g, fit.AcceptanceLimits())
    assert set(err.value.missing) == {"+x", "-x", "+y", "-y", "-z"}
    assert "no pose has gravity near sensor +x, -x, +y, -y, -z" in str(err.value)


def test_gravity_and_rpy_entries_plan_to_what_they_ask() -> None:
    kin = kinematics_for([0.0, 0.0, 0.0])
    pose_file = poses.PoseFile(position=[0.5, 0.1, 0.45], pose=[
        poses.PoseEntry(rpy_deg=[180.0, 15.0, 170.0]),
        poses.PoseEntry(gravity=[1.0, 0.0, 0.0], position=[0.55, 0.0, 0.4]),
    ])
    a, b = poses.plan_poses(pose_file, kin, HOME, LIMITS, MARGIN)
    T, _ = kin.flange(a.q)
    np.testing.assert_allclose(T[:3, 3], [0.5, 0.1, 0.45], atol=1e-5)
    from hgcli.core.spatial import rpy_to_matrix

    np.testing.assert_allclose(T[:3, :3], rpy_to_matrix(np.deg2rad([180.0, 15.0, 170.0])),
                               atol=1e-5)
    np.testing.assert_allclose(b.gravity_in_sensor, [9.81, 0, 0], atol=1e-4)
    np.testing.assert_allclose(kin.flange(b.q)[0][:3, 3], [0.55, 0.0, 0.4], atol=1e-5)


@pytest.mark.parametrize(("entry", "message"), [
    ({"q_deg": [0] * 7, "gravity": [0, 0, 1]}, "exactly one of q_deg, rpy_deg, gravity"),
    ({}, "exactly one of q_deg, rpy_deg, gravity"),
    ({"gravity": [0, 0, 0]}, "non-zero direction"),
    ({"q_deg": [0] * 6}, "q_deg"),
    ({"q_deg": [0] * 7, "position": [0, 0, 1]}, "position goes with"),
    ({"gravity": [0, 0, 1], "speed": 3}, "pose.0.speed: unknown field"),
])
def test_bad_pose_file_entries_are_one_line_errors(tmp_path: Path, entry, message) -> None:
    import tomli_w

    path = tmp_path / "p.toml"
    path.write_text(tomli_w.dumps({"pose": [entry]}))
    with pytest.raises(ConfigError, match=message) as err:
        poses.load_pose_file(path)
    assert str(err.value).startswith(str(path))
    assert "\n" not in str(err.value)


def test_missing_or_empty_pose_file(tmp_path: Path) -> None:
    with pytest.raises(ConfigError, match="file not found"):
        poses.load_pose_file(tmp_path / "none.toml")
    (tmp_path / "empty.toml").write_text("")
    with pytest.raises(ConfigError, match="pose: Field required"):
        poses.load_pose_file(tmp_path / "empty.toml")


def test_inverse_kinematics_round_trip() -> None:
    kin = kinematics_for([0.0, 0.0, 0.0])
    rng = np.random.default_rng(0)
    for _ in range(10):
        q = HOME + rng.normal(size=7) * 0.4
        T, _ = kin.flange(q)
        sol = solve_flange_pose(kin, T, HOME, LIMITS)
        assert sol.converged
        np.testing.assert_allclose(kin.flange(sol.q)[0], T, atol=1e-5)
    far = np.eye(4)
    far[:3, 3] = [2.0, 0.0, 0.3]
    sol = solve_flange_pose(kin, far, HOME, LIMITS)
    assert not sol.converged and sol.position_error > 0.5
