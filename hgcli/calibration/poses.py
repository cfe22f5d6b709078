"""Calibration pose sets: the default spread of gravity directions, pose files, and planning
every pose to joint positions (reachable, clear of the joint limits) before the robot moves.

A pose file (TOML) lists ``[[pose]]`` tables, each one of:

- ``q_deg = [7 values]``: joint positions [deg];
- ``rpy_deg = [r, p, y]``: the flange orientation in the base frame [deg] (roll, pitch, yaw about
  fixed x, y, z), at ``position`` [m] or the working position;
- ``gravity = [x, y, z]``: the wanted direction of gravity in the sensor frame; the planner picks
  the reachable orientation (rotation about the vertical) nearest the previous pose.

A top-level ``position = [x, y, z]`` [m] sets the working position of the flange (default: where
the flange is when the calibration starts). ``name`` labels a pose in messages.
"""

from __future__ import annotations

import logging
from dataclasses import dataclass
from pathlib import Path

import numpy as np
from numpy.typing import NDArray
from pydantic import Field, model_validator

from hgcli.config import Strict, Vec3, load
from hgcli.core.compensation import STANDARD_GRAVITY
from hgcli.core.spatial import exp_so3, rpy_to_matrix
from hgcli.kinematics import Kinematics
from hgcli.robot_model import JointLimits

from .errors import UnreachablePoseError
from .reach import limit_margin, margin_problem, solve_flange_pose

log = logging.getLogger(__name__)

Array = NDArray[np.float64]


class PoseEntry(Strict):
    """One pose of a pose file: joint positions, a flange orientation, or a gravity direction."""

    name: str | None = None
    q_deg: list[float] | None = Field(default=None, min_length=7, max_length=7)
    rpy_deg: Vec3 | None = None
    gravity: Vec3 | None = None
    position: Vec3 | None = None

    @model_validator(mode="after")
    def _one_kind(self) -> PoseEntry:
        kinds = [k for k in ("q_deg", "rpy_deg", "gravity") if getattr(self, k) is not None]
        if len(kinds) != 1:
            raise ValueError("give exactly one of q_deg, rpy_deg, gravity"
                             + (f" (got {', '.join(kinds)})" if kinds else ""))
        if self.q_deg is not None and self.position is not None:
            raise ValueError("position goes with rpy_deg or gravity, not q_deg")
        if self.gravity is not None and float(np.linalg.norm(self.gravity)) < 1e-6:
            raise ValueError("gravity: must be a non-zero direction")
        return self


class PoseFile(Strict):
    """A user's pose set (``hg calibrate --poses FILE``)."""

    position: Vec3 | None = Field(default=None, description="working position of the flange [m]")
    pose: list[PoseEntry] = Field(min_length=1)


@dataclass(frozen=True)
class PlannedPose:
    """A pose the robot will visit.

    Attributes:
        label: how messages name it.
        q: joint target [rad].
        gravity_in_sensor: gravity in the sensor frame there, predicted [m/s^2].
        margin: smallest distance of a joint to its limit [rad].
    """

    label: str
    q: Array
    gravity_in_sensor: Array
    margin: float


def load_pose_file(path: Path) -> PoseFile:
    """Read and validate a pose file (one-line :class:`~hgcli.errors.ConfigError` if bad)."""
    return load(PoseFile, path)


def direction(tilt_deg: float, azimuth_deg: float) -> list[float]:
    """Unit vector at ``tilt_deg`` from the sensor's +z axis, ``azimuth_deg`` about it."""
    t, a = np.deg2rad(tilt_deg), np.deg2rad(azimuth_deg)
    return [float(np.sin(t) * np.cos(a)), float(np.sin(t) * np.sin(a)), float(np.cos(t))]


def default_pose_file(max_tilt_deg: float = 135.0) -> PoseFile:
    """About 12 gravity directions spread over the sphere, in the sensor frame.

    Tool down (gravity along sensor +z); tilted 45 deg at four rolls; horizontal at four rolls
    between those; tilted up to ``max_tilt_deg`` at three rolls. The rolls about the tool axis
    are what turns one tilt into several sensor-frame directions.
    """
    # Ring by ring, each ring's rolls in the order that makes the shortest moves on an iiwa.
    rings = [(0.0, [0.0]), (45.0, [0.0, 90.0, 180.0, 270.0]),
             (90.0, [315.0, 225.0, 135.0, 45.0]), (max_tilt_deg, [60.0, 180.0, 300.0])]
    entries = [PoseEntry(name=f"tilt {tilt:.0f} deg roll {az:.0f} deg" if tilt else "tool down",
                         gravity=direction(tilt, az))
               for tilt, azimuths in rings if tilt <= max_tilt_deg for az in azimuths]
    return PoseFile(pose=entries)


def bias_pose_file() -> PoseFile:
    """Two poses for ``--bias-only``: tool down and tilted 45 deg."""
    return PoseFile(pose=[PoseEntry(name="tool down", gravity=direction(0.0, 0.0)),
                          PoseEntry(name="tilt 45 deg", gravity=direction(45.0, 0.0))])


def _rotation_between(a: Array, b: Array) -> Array:
    """The smallest rotation taking unit vector ``a`` to unit vector ``b``."""
    axis = np.cross(a, b)
    s, c = float(np.linalg.norm(axis)), float(np.dot(a, b))
    if s < 1e-9:
        if c > 0:
            return np.eye(3)
        perp = np.cross(a, [1.0, 0.0, 0.0])
        if np.linalg.norm(perp) < 1e-6:
            perp = np.cross(a, [0.0, 1.0, 0.0])
        return exp_so3(np.pi * perp / np.linalg.norm(perp))
    return exp_so3(axis / s * np.arctan2(s, c))


def plan_poses(poses: PoseFile, kin: Kinematics, q_start: Array, limits: JointLimits,
               margin: float, strict: bool = True, yaw_candidates: int = 12) -> list[PlannedPose]:
    """Joint targets for every pose, each reachable and at least ``margin`` [rad] from every
    joint limit; checked before anything moves.

    Args:
        poses: the pose set.
        kin: the kinematics with the tool's sensor frame.
        q_start: where the robot is [rad] (seed, and the default working position).
        limits: the joint limits.
        margin: required distance to every joint limit [rad].
        strict: raise for a pose that cannot be reached (a user's file); if False, skip it
            (the default set, which has more directions than it needs).
        yaw_candidates: rotations about the vertical tried for a ``gravity`` pose.

    Raises:
        UnreachablePoseError: ``strict`` and a pose is out of reach or too close to a limit.
    """
    T_start, _ = kin.flange(np.asarray(q_start, dtype=float))
    working = np.asarray(poses.position if poses.position is not None else T_start[:3, 3])
    R_flange_sensor = kin.T_flange_sensor[:3, :3]
    R_ref = T_start[:3, :3] @ R_flange_sensor
    down = STANDARD_GRAVITY / np.linalg.norm(STANDARD_GRAVITY)
    planned: list[PlannedPose] = []
    previous = np.asarray(q_start, dtype=float)
    for k, entry in enumerate(poses.pose):
        label = f"pose {k + 1}" + (f" ({entry.name})" if entry.name else "")
        try:
            q = _plan_entry(entry, kin, working, R_ref, R_flange_sensor, down, previous,
                            np.asarray(q_start, dtype=float), limits, margin, yaw_candidates)
        except UnreachablePoseError as err:
            if strict:
                raise UnreachablePoseError(label, err.reason) from None
            log.info("skipping %s: %s", label, err.reason)
            continue
        R_base_sensor = kin.flange(q)[0][:3, :3] @ R_flange_sensor
        planned.append(PlannedPose(label, q, R_base_sensor.T @ STANDARD_GRAVITY,
                                   float(limit_margin(q, limits).min())))
        previous = q
    return planned


def _plan_entry(entry: PoseEntry, kin: Kinematics, working: Array, R_ref: Array,
                R_flange_sensor: Array, down: Array, previous: Array, q_start: Array,
                limits: JointLimits, margin: float, yaw_candidates: int) -> Array:
    if entry.q_deg is not None:
        q = np.deg2rad(entry.q_deg)
        problem = margin_problem(q, limits, margin)
        if problem:
            raise UnreachablePoseError("", problem)
        return q
    position = np.asarray(entry.position if entry.position is not None else working)
    if entry.rpy_deg is not None:
        T = np.eye(4)
        T[:3, :3] = rpy_to_matrix(np.deg2rad(entry.rpy_deg))
        T[:3, 3] = position
        best, problem = _best_solution([T], kin, previous, q_start, limits, margin)
        if best is None:
            raise UnreachablePoseError("", f"flange at {np.round(position, 3).tolist()} m, rpy "
                                           f"{entry.rpy_deg} deg: {problem}")
        return best
    assert entry.gravity is not None
    u = np.asarray(entry.gravity, dtype=float) / np.linalg.norm(entry.gravity)
    # Orientations with gravity along u in the sensor frame: R_base_sensor u = down, i.e. one
    # such rotation (the nearest to the start) turned about the vertical by any yaw.
    R0 = _rotation_between(R_ref @ u, down) @ R_ref
    targets = []
    for yaw in np.linspace(0.0, 2 * np.pi, yaw_candidates, endpoint=False):
        T = np.eye(4)
        T[:3, :3] = exp_so3(np.array([0.0, 0.0, yaw])) @ R0 @ R_flange_sensor.T
        T[:3, 3] = position
        targets.append(T)
    best, problem = _best_solution(targets, kin, previous, q_start, limits, margin)
    if best is None:
        where = np.round(position, 3).tolist()
        raise UnreachablePoseError("", f"no orientation with gravity along sensor "
                                       f"{np.round(u, 3).tolist()} at {where} m is reachable: "
                                       f"{problem}")
    return best


def _best_solution(targets: list[Array], kin: Kinematics, previous: Array, q_start: Array,
                   limits: JointLimits, margin: float) -> tuple[Array | None, str]:
    """The reachable solution quickest to reach from ``previous``, or None and the reason."""
    best: Array | None = None
    best_cost = np.inf
    problem = "out of reach"
    for T in targets:
        for seed in (previous, q_start):  # the start pose only when the previous one fails
            sol = solve_flange_pose(kin, T, seed, limits)
            if not sol.converged:
                problem = (f"out of reach (inverse kinematics ends {sol.position_error * 1e3:.1f}"
                           f" mm and {np.degrees(sol.rotation_error):.1f} deg away)")
                continue
            why = margin_problem(sol.q, limits, margin)
            if why:
                problem = why
                continue
            # The slowest joint's travel time at its speed limit: what the move will take.
            cost = float(np.max(np.abs(sol.q - previous) / limits.qdot_max))
            if cost < best_cost:
                best, best_cost = sol.q, cost
            break
    return best, problem
