"""Driving the robot through the calibration poses and averaging what the sensor reads there.

For each pose: a jerk-limited, time-optimal joint move from the last command
(:mod:`hgcli.calibration.motion`, ruckig), commanded every control period; then the pose held for
``settle_s`` while the tool comes to rest; then ``average_s`` of samples: the wrench (fresh
samples only), the external joint torques and the joint positions.

The robot is driven by :class:`PosePlayer` through the same control loop as hand-guiding
(:func:`hgcli.loop.run`), so the watchdog (stale sensor, frozen robot clock), the hold on any
failure, Ctrl-C and SIGTERM behave the same in both. The wrench source is read every tick, moving
or not, so a sensor that stops streaming is noticed at once. On any failure the robot holds its
last command (it stops where it is) and
:class:`~hgcli.calibration.errors.CalibrationAborted` is raised.
"""

from __future__ import annotations

import logging
import math
from collections.abc import Callable, Sequence
from dataclasses import dataclass
from typing import Protocol

import numpy as np
from numpy.typing import NDArray

from hgcli import loop
from hgcli.core.compensation import STANDARD_GRAVITY
from hgcli.core.snapshot import KinematicsSnapshot
from hgcli.core.spatial import skew
from hgcli.errors import WrenchSourceError
from hgcli.kinematics import Kinematics
from hgcli.plugin_api import RobotDriver, RobotState, WrenchSample, WrenchSource
from hgcli.robot_model import JointLimits

from .errors import CalibrationAborted
from .motion import JointMove, plan_move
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
        max_jerk: joint jerk limit [rad/s^3].
        settle_s: wait at each pose before sampling [s].
        average_s: sampling time at each pose [s].
        stale_timeout_s: the longest the wrench source may go without a new sample [s].
        progress_every: ticks between progress reports.
    """

    speed_fraction: float = 0.3
    max_acceleration: float = 1.0
    max_jerk: float = 10.0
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


#: on_measured(measurements): every pose measured so far, called after each.
MeasuredFn = Callable[[list[PoseMeasurement]], None]


def jacobian_at_sensor(kin: KinematicsSnapshot) -> Array:
    """The Jacobian at the sensor origin from the TCP's: v_s = v_tcp + w x (p_s - p_tcp)."""
    J = kin.J_base_tcp.copy()
    J[:3] += skew(kin.p_base_tcp - kin.p_base_sensor) @ J[3:]
    return J


def plan_moves(poses: Sequence[PlannedPose], q_start: Array, limits: JointLimits,
               settings: MotionSettings) -> list[JointMove]:
    """The move into every pose, each from the previous one."""
    moves = []
    q = np.asarray(q_start, dtype=float)
    for pose in poses:
        moves.append(plan_move(q, pose.q, settings.speed_fraction * limits.qdot_max,
                               settings.max_acceleration, settings.max_jerk))
        q = pose.q
    return moves


def planned_duration(moves: Sequence[JointMove], settings: MotionSettings) -> float:
    """Robot time the procedure takes [s]."""
    return sum(m.duration for m in moves) + len(moves) * (settings.settle_s + settings.average_s)


class PosePlayer:
    """A commander (:class:`hgcli.loop.Commander`) that visits the poses and averages there.

    Each pose: ``move`` (the planned trajectory, one sample per tick), ``settle`` (the pose
    held), ``sample`` (the pose held while the readings are collected). :attr:`measurements`
    grows by one per pose; :attr:`finished` says so after the last.
    """

    def __init__(self, poses: Sequence[PlannedPose], kinematics: Kinematics, limits: JointLimits,
                 period: float, settings: MotionSettings, progress: ProgressFn | None = None,
                 observer: Observer | None = None,
                 on_measured: MeasuredFn | None = None) -> None:
        self.poses = list(poses)
        self.on_measured = on_measured
        self.kinematics, self.limits, self.period = kinematics, limits, period
        self.settings = settings
        self.progress = progress or (lambda done, total, what: None)
        self.observer = observer
        self.measurements: list[PoseMeasurement] = []
        self.phase = "the start"
        self._script: list[tuple[str, int, int]] = []  # (phase, pose index, ticks)
        self._moves: list[JointMove] = []
        self.total = 0.0
        self._ticks = 0

    # -- Commander --------------------------------------------------------------------------
    def start(self, state: RobotState, kin: KinematicsSnapshot, sample: WrenchSample) -> None:
        q0 = state.q if state.q_commanded is None else state.q_commanded
        self._moves = plan_moves(self.poses, q0, self.limits, self.settings)
        self.total = planned_duration(self._moves, self.settings)
        settle = round(self.settings.settle_s / self.period)
        average = max(round(self.settings.average_s / self.period), 2)
        for k, move in enumerate(self._moves):
            self._script += [("moving", k, math.ceil(move.duration / self.period)),
                             ("settling", k, settle), ("sampling", k, average)]
        self._script.reverse()  # popped from the end
        self._in_phase = 0
        self._samples: tuple[list[Array], list[Array], list[Array]] = ([], [], [])

    def step(
        self, state: RobotState, kin: KinematicsSnapshot, sample: WrenchSample
    ) -> loop.Command:
        while self._script and self._script[-1][2] == 0:  # a move of no length
            self._script.pop()
        what, k, n = self._script[-1]
        pose = self.poses[k]
        self.phase = f"{pose.label} ({k + 1}/{len(self.poses)}): {what}"
        self._in_phase += 1
        if what == "moving":
            q = self._moves[k].sample(self._in_phase * self.period)[0]
        else:
            q = pose.q
            if what == "sampling":
                wrenches, taus, qs = self._samples
                if sample.fresh:
                    wrenches.append(sample.wrench.as_array())
                taus.append(state.tau_external)
                qs.append(state.q)
        if self._in_phase >= n:
            self._end_phase()
        self._tick(state)
        return loop.Command(np.array(q, dtype=float))

    @property
    def finished(self) -> str | None:
        if self._moves and not self._script:
            return "every calibration pose measured"
        return None

    # -- phases -------------------------------------------------------------------------------
    def _end_phase(self) -> None:
        what, k, n = self._script.pop()
        self._in_phase = 0
        if what != "sampling":
            return
        wrenches, taus, qs = self._samples
        self._samples = ([], [], [])
        if not wrenches:
            raise WrenchSourceError(f"no fresh sample in {n * self.period:g} s")
        self.measurements.append(self._average(self.poses[k], wrenches, taus, qs, n))
        if self.observer is not None:
            self.observer.sample(k, self.measurements[-1].q, self.measurements[-1].wrench_mean)
        if self.on_measured is not None:
            self.on_measured(self.measurements)
        if not self._script:
            self.progress(self.total, self.total, "done")

    def _average(self, pose: PlannedPose, wrenches: list[Array], taus: list[Array],
                 qs: list[Array], n: int) -> PoseMeasurement:
        W, tau, Q = np.array(wrenches), np.array(taus), np.array(qs)
        q_mean = Q.mean(axis=0)
        kin = self.kinematics.compute(q_mean)
        speed = _rest_speed(Q, self.period)
        return PoseMeasurement(
            label=pose.label, q=q_mean, R_base_sensor=kin.R_base_sensor,
            J_base_sensor=jacobian_at_sensor(kin),
            wrench_mean=W.mean(axis=0),
            wrench_std=W.std(axis=0, ddof=1) if len(W) > 1 else np.zeros(6),
            wrench_samples=len(W), tau_mean=tau.mean(axis=0), tau_std=tau.std(axis=0, ddof=1),
            ticks=n, max_joint_speed=speed,
        )

    def _tick(self, state: RobotState) -> None:
        self._ticks += 1
        if self._ticks % max(self.settings.progress_every, 1) == 0:
            self.progress(min(self._ticks * self.period, self.total), self.total, self.phase)
            if self.observer is not None:
                self.observer.robot(state.time, state.q)


def _rest_speed(Q: Array, period: float, window_s: float = 0.05) -> float:
    """The fastest any joint moved while sampling [rad/s], over windows of ``window_s``: a
    real encoder's quantization step between two ticks is not motion (one step of 1e-5 rad in
    1 ms would read 0.01 rad/s)."""
    if len(Q) < 2:
        return 0.0
    k = max(1, min(len(Q) - 1, round(window_s / period)))
    return float(np.abs(Q[k:] - Q[:-k]).max() / (k * period))


def measure(robot: RobotDriver, source: WrenchSource, kinematics: Kinematics,
            poses: Sequence[PlannedPose], limits: JointLimits, period: float,
            settings: MotionSettings, progress: ProgressFn | None = None,
            observer: Observer | None = None,
            sinks: Sequence[loop.Sink] = (),
            on_measured: MeasuredFn | None = None) -> list[PoseMeasurement]:
    """Visit every pose and average the readings there, through the control loop.

    The robot and the source must be open.

    Args:
        robot, source: the plugins.
        kinematics: with the tool's sensor and TCP frames.
        poses: the planned poses, in order.
        limits: joint limits (speeds for the trajectory).
        period: control period [s].
        settings: speeds, settle and sampling times.
        progress: called every ``settings.progress_every`` ticks.
        observer: shown the robot every ``settings.progress_every`` ticks and every average.
        sinks: the loop's sinks (they receive every tick).
        on_measured: called with the poses measured so far, after each.

    Raises:
        CalibrationAborted: the robot or the sensor failed; the robot holds its last command.
        KeyboardInterrupt: Ctrl-C or SIGTERM; the robot holds its last command.
    """
    player = PosePlayer(poses, kinematics, limits, period, settings, progress, observer,
                        on_measured)
    # No hand wrench to watch (the tool is what is being identified); a sensor silent for
    # longer than the stale timeout, or a robot clock that stops, holds the robot.
    watchdog = loop.Watchdog(stale_wrench_s=settings.stale_timeout_s,
                             max_hand_force=math.inf, max_hand_torque=math.inf)
    with loop.sigterm_stops():
        outcome = loop.run(robot, source, kinematics, player, sinks, watchdog=watchdog)
    if outcome.interrupted:
        raise KeyboardInterrupt(outcome.reason)
    if not outcome.ok or len(player.measurements) != len(player.poses):
        what, _, reason = outcome.reason.partition(": ")
        if what not in ("wrench source", "robot"):
            what, reason = "robot", outcome.reason
        raise CalibrationAborted(
            f"{what} failed at {player.phase}: {reason}; the robot holds "
            "where it is and nothing was written")
    return player.measurements
