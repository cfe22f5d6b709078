"""Driving the robot through the calibration poses and averaging what the sensor reads there.

For each pose: a smooth joint trajectory from the last command (``hgcli.core.trajectory``),
commanded every control period; then the pose held for ``settle_s`` while the tool comes to
rest; then ``average_s`` of samples: the wrench (fresh samples only), the external joint torques
and the joint positions. The wrench source is read every tick, moving or not, so a sensor that
stops streaming is noticed at once. On any failure the robot is told to hold its last command
(it stops where it is) and :class:`~hgcli.calibration.errors.CalibrationAborted` is raised.
"""

from __future__ import annotations

import logging
import math
from collections.abc import Callable, Sequence
from dataclasses import dataclass
from typing import Protocol

import numpy as np
from numpy.typing import NDArray

from hgcli.core import trajectory
from hgcli.core.compensation import STANDARD_GRAVITY
from hgcli.core.snapshot import KinematicsSnapshot
from hgcli.core.spatial import skew
from hgcli.errors import DriverError, HgError, WrenchSourceError
from hgcli.kinematics import Kinematics
from hgcli.plugin_api import RobotDriver, RobotState, WrenchSource
from hgcli.robot_model import JointLimits

from .errors import CalibrationAborted
from .poses import PlannedPose

log = logging.getLogger(__name__)

Array = NDArray[np.float64]

#: progress(done [s], total [s], what): planned robot time done and in all, and the phase.
ProgressFn = Callable[[float, float, str], None]


class Observer(Protocol):
    """Something that watches the procedure (the rerun view, ``hgcli.viz.calibration``)."""

    def robot(self, t: float, q: Array) -> None:
        """The robot at time ``t`` [s] (every ``progress_every`` ticks)."""

    def sample(self, index: int, q: Array, wrench_in_sensor: Array) -> None:
        """The averaged wrench [N, N·m] at pose ``index``."""


@dataclass(frozen=True)
class MotionSettings:
    """How the robot moves and samples.

    Attributes:
        speed_fraction: joint speed limit as a fraction of each joint's maximum speed.
        max_acceleration: joint acceleration limit [rad/s^2].
        profile: the trajectory's time scaling (``quintic`` or ``trapezoid``).
        settle_s: wait at each pose before sampling [s].
        average_s: sampling time at each pose [s].
        stale_timeout_s: the longest the wrench source may go without a new sample [s].
        progress_every: ticks between progress reports.
    """

    speed_fraction: float = 0.3
    max_acceleration: float = 1.0
    profile: trajectory.Profile = "quintic"
    settle_s: float = 1.5
    average_s: float = 1.0
    stale_timeout_s: float = 0.25
    progress_every: int = 50


@dataclass(frozen=True)
class PoseMeasurement:
    """What the robot and the sensor reported at rest in one pose.

    Attributes:
        label: the pose's name in messages.
        q: mean measured joint positions [rad].
        R_base_sensor: sensor orientation at ``q``.
        J_base_sensor: 6 x n Jacobian at the sensor origin at ``q`` (base frame).
        wrench_mean, wrench_std: mean and standard deviation of the fresh wrench samples
            [fx, fy, fz, tx, ty, tz] in the sensor frame [N, N·m].
        wrench_samples: how many fresh samples.
        tau_mean, tau_std: the same for the external joint torques [N·m].
        ticks: control ticks sampled.
        max_joint_speed: the fastest any joint moved while sampling [rad/s].
    """

    label: str
    q: Array
    R_base_sensor: Array
    J_base_sensor: Array
    wrench_mean: Array
    wrench_std: Array
    wrench_samples: int
    tau_mean: Array
    tau_std: Array
    ticks: int
    max_joint_speed: float

    @property
    def gravity_in_sensor(self) -> Array:
        """g_s = R_base_sensor^T g_base [m/s^2]."""
        return self.R_base_sensor.T @ STANDARD_GRAVITY


def jacobian_at_sensor(kin: KinematicsSnapshot) -> Array:
    """The Jacobian at the sensor origin from the TCP's: v_s = v_tcp + w x (p_s - p_tcp)."""
    J = kin.J_base_tcp.copy()
    J[:3] += skew(kin.p_base_tcp - kin.p_base_sensor) @ J[3:]
    return J


def plan_moves(poses: Sequence[PlannedPose], q_start: Array, limits: JointLimits,
               settings: MotionSettings) -> list[trajectory.JointTrajectory]:
    """The trajectory into every pose, each from the previous one."""
    moves = []
    q = np.asarray(q_start, dtype=float)
    for pose in poses:
        moves.append(trajectory.plan(q, pose.q, settings.speed_fraction * limits.qdot_max,
                                     settings.max_acceleration, settings.profile))
        q = pose.q
    return moves


def planned_duration(moves: Sequence[trajectory.JointTrajectory],
                     settings: MotionSettings) -> float:
    """Robot time the procedure takes [s]."""
    return sum(m.duration for m in moves) + len(moves) * (settings.settle_s + settings.average_s)


class _Ticker:
    """Commands, reads and watches the sensor, one control tick at a time."""

    def __init__(self, robot: RobotDriver, source: WrenchSource, kinematics: Kinematics,
                 settings: MotionSettings, state: RobotState) -> None:
        self.robot, self.source, self.kinematics = robot, source, kinematics
        self.settings = settings
        self.state = state
        self.last_command = (state.q if state.q_commanded is None else state.q_commanded).copy()
        self.last_fresh = state.time

    def tick(self, q: Array) -> tuple[RobotState, Array | None]:
        """Command ``q``, read the robot and the sensor; the wrench if the sample is fresh."""
        self.robot.command(q)
        self.last_command = np.asarray(q, dtype=float).copy()
        self.state = self.robot.read()
        sample = self.source.read(self.state, self.kinematics.compute(self.state.q))
        if sample.fresh:
            self.last_fresh = self.state.time
            return self.state, sample.wrench.as_array()
        if self.state.time - self.last_fresh > self.settings.stale_timeout_s:
            raise WrenchSourceError(f"no new sample for {self.state.time - self.last_fresh:.3f} s "
                                    f"(allowed {self.settings.stale_timeout_s:g} s)")
        return self.state, None


def measure(robot: RobotDriver, source: WrenchSource, kinematics: Kinematics,
            poses: Sequence[PlannedPose], limits: JointLimits, period: float,
            settings: MotionSettings, progress: ProgressFn | None = None,
            observer: Observer | None = None) -> list[PoseMeasurement]:
    """Visit every pose and average the readings there.

    The robot and the source must be open and the source bound to the robot.

    Args:
        robot, source: the plugins.
        kinematics: with the tool's sensor and TCP frames.
        poses: the planned poses, in order.
        limits: joint limits (speeds for the trajectory).
        period: control period [s].
        settings: speeds, settle and sampling times.
        progress: called every ``settings.progress_every`` ticks.
        observer: shown the robot every ``settings.progress_every`` ticks and every average.

    Raises:
        CalibrationAborted: the robot or the sensor failed; the robot holds its last command.
    """
    state = robot.read()
    ticker = _Ticker(robot, source, kinematics, settings, state)
    phase = "the start"
    try:
        source.read(state, kinematics.compute(state.q))
        moves = plan_moves(poses, ticker.last_command, limits, settings)
        total = planned_duration(moves, settings)
        report = progress or (lambda done, total, what: None)
        clock = _Clock(report, total, settings.progress_every, period, ticker, observer)
        results = []
        for k, (pose, move) in enumerate(zip(poses, moves, strict=True)):
            where = f"{pose.label} ({k + 1}/{len(poses)})"
            phase = f"{where}: moving"
            for i in range(1, math.ceil(move.duration / period) + 1):
                ticker.tick(move.sample(i * period).q)
                clock.advance(phase)
            phase = f"{where}: settling"
            for _ in range(round(settings.settle_s / period)):
                ticker.tick(pose.q)
                clock.advance(phase)
            phase = f"{where}: sampling"
            results.append(_sample(ticker, pose, max(round(settings.average_s / period), 2),
                                   period, clock, phase))
            if observer is not None:
                observer.sample(k, results[-1].q, results[-1].wrench_mean)
        report(total, total, "done")
        return results
    except (WrenchSourceError, DriverError) as err:
        _hold(robot, ticker.last_command)
        what = "wrench source" if isinstance(err, WrenchSourceError) else "robot"
        raise CalibrationAborted(
            f"{what} failed at {phase}: {err}; the robot holds "
            "where it is and nothing was written") from err
    except KeyboardInterrupt:
        _hold(robot, ticker.last_command)
        raise


def _sample(ticker: _Ticker, pose: PlannedPose, n: int, period: float, clock: _Clock,
            phase: str) -> PoseMeasurement:
    wrenches, taus, qs = [], [], []
    for _ in range(n):
        state, wrench = ticker.tick(pose.q)
        if wrench is not None:
            wrenches.append(wrench)
        taus.append(state.tau_external)
        qs.append(state.q)
        clock.advance(phase)
    if not wrenches:
        raise WrenchSourceError(f"no fresh sample in {n * period:g} s")
    W, tau, Q = np.array(wrenches), np.array(taus), np.array(qs)
    q_mean = Q.mean(axis=0)
    kin = ticker.kinematics.compute(q_mean)
    speed = float(np.abs(np.diff(Q, axis=0)).max() / period) if len(Q) > 1 else 0.0
    return PoseMeasurement(
        label=pose.label, q=q_mean, R_base_sensor=kin.R_base_sensor,
        J_base_sensor=jacobian_at_sensor(kin),
        wrench_mean=W.mean(axis=0), wrench_std=W.std(axis=0, ddof=1) if len(W) > 1 else np.zeros(6),
        wrench_samples=len(W), tau_mean=tau.mean(axis=0), tau_std=tau.std(axis=0, ddof=1),
        ticks=n, max_joint_speed=speed,
    )


class _Clock:
    """Planned robot time done, reported (and the robot shown) every few ticks."""

    def __init__(self, report: ProgressFn, total: float, every: int, period: float,
                 ticker: _Ticker, observer: Observer | None) -> None:
        self.report, self.total, self.every, self.period = report, total, max(every, 1), period
        self.ticker, self.observer = ticker, observer
        self.ticks = 0

    def advance(self, phase: str) -> None:
        self.ticks += 1
        if self.ticks % self.every == 0:
            self.report(min(self.ticks * self.period, self.total), self.total, phase)
            if self.observer is not None:
                self.observer.robot(self.ticker.state.time, self.ticker.state.q)


def _hold(robot: RobotDriver, q: Array) -> None:
    try:
        robot.hold(q)
    except HgError as err:  # already failing: keep the first error
        log.warning("could not hold the robot: %s", err)
