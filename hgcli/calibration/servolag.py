"""`hg calibrate --servo-lag`: how far each joint's position servo stays behind a moving command.

A position servo that holds its motor by a finite stiffness stays behind a moving command by
the gears' friction and the damping over that stiffness (eq. (S4), ``controller.servo_lag``).
The joint-torque sensor sits on the link side of the gears and never sees the friction, so the
control law cannot correct it from its measurements until the tool has turned; it is fed
forward instead, with the two numbers per joint this procedure identifies.

With the tool mounted and free (not clamped), each joint in turn moves by ``amplitude`` out and
back at each of the ``speeds``, the others held (out towards the joint's upper limit, or its
lower one where the upper has no room). During the middle of each constant-speed
stretch the procedure averages the joint's servo error: the command the robot executes
(``RobotState.q_commanded``) minus the motor position it reports. Out and back cover the same
stretch of joint, so the load of the arm's weight is the same both ways: half the difference
of the two averages is the part that turns sign with the motion, which eq. (S5)
(``core.stiffness.servo_lag_fit``) fits with c tanh(v / v_s) + d v.

The result is written as ``[hold] servo_lag_coulomb`` and ``servo_lag_velocity`` of a guide
config. Only the robot's own readings are used (no wrench, no model). docs/calibration.md.
"""

from __future__ import annotations

from dataclasses import dataclass, field, replace
from typing import Any

import numpy as np
from numpy.typing import NDArray

from hgcli import loop
from hgcli.config import MAX_SERVO_COULOMB_LAG, MAX_SERVO_VELOCITY_LAG, GuideConfig
from hgcli.core import stiffness as model
from hgcli.core.snapshot import KinematicsSnapshot
from hgcli.plugin_api import RobotState, WrenchSample

from .errors import CalibrationError
from .hold import Bench, HoldRequest, Identified, hold_line, on_robot, rounded, write_identified

Array = NDArray[np.float64]


@dataclass(frozen=True)
class LagSettings:
    """How the joints are moved.

    Attributes:
        amplitude: how far each joint moves out and back [rad].
        speeds: the constant joint speeds [rad/s], at least two, distinct.
        ramp_s: the time to reach each speed and to stop from it [s].
        settle_s: the wait at rest after each stretch [s].
        sample_fraction: the middle part of each constant-speed stretch averaged.
        smoothing: v_s of eq. (S4) [rad/s] (the guide config's ``servo_lag_smoothing``).
    """

    amplitude: float = 0.05
    speeds: tuple[float, ...] = (0.05, 0.15)
    ramp_s: float = 0.1
    settle_s: float = 0.3
    sample_fraction: float = 0.5
    smoothing: float = 0.02


@dataclass
class LagResult:
    """What the procedure measured and identified, per joint."""

    coulomb: Array  # c [rad]
    velocity: Array  # d [s]
    speeds: Array  # (k,) [rad/s]
    lag: Array  # (k, n): the half differences [rad]
    q_start: Array
    joint_names: tuple[str, ...] = ()


def stretch(amplitude: float, speed: float, ramp_s: float, period: float) -> Array:
    """The offsets [rad] of one move by about ``amplitude`` at ``speed``, one per tick: the
    speed ramps up and down linearly over ``ramp_s`` (a trapezoid) and cruises at exactly
    ``speed`` (the fit takes it as the joint's speed); the last offset is the amplitude within
    one tick's travel (and has the amplitude's sign).

    Raises:
        ValueError: the move is too short to cruise at ``speed`` for at least ``ramp_s``.
    """
    ramp = max(1, round(ramp_s / period))
    # the two ramps travel as far as ramp + 1 ticks of cruise
    cruise = round(abs(amplitude) / speed / period) - ramp - 1
    if cruise < ramp:
        raise ValueError(
            f"a move of {amplitude:g} rad at {speed:g} rad/s has no constant-speed stretch to "
            f"measure (ramps of {ramp_s:g} s): a larger amplitude or a lower speed"
        )
    up = np.arange(1, ramp + 1) / ramp
    v = np.concatenate([up, np.ones(cruise), up[::-1]])
    return np.copysign(speed * period, amplitude) * np.cumsum(v)


class LagProbe:
    """A commander (:class:`hgcli.loop.Commander`) that moves each joint out and back at each
    speed and averages its servo error in the middle of each stretch."""

    #: [rad] how far from a joint's limit its move must stay
    LIMIT_MARGIN = 0.1

    def __init__(self, n: int, period: float, settings: LagSettings,
                 q_min: Array | None = None, q_max: Array | None = None) -> None:  # fmt: skip
        self.n, self.period, self.settings = n, period, settings
        self.q_min = np.full(n, -np.inf) if q_min is None else np.asarray(q_min, dtype=float)
        self.q_max = np.full(n, np.inf) if q_max is None else np.asarray(q_max, dtype=float)
        self.phase = "the start"
        # errors[speed][joint] = [mean out, mean back]
        self.errors = np.full((len(settings.speeds), n, 2), np.nan)
        #: per joint, +1 where it moves out towards its upper limit, -1 towards its lower one
        self.sense = np.ones(n)

    def start(self, state: RobotState, kin: KinematicsSnapshot, sample: WrenchSample) -> None:
        if state.q_commanded is None:
            raise CalibrationError(
                "the robot does not report the command it executes (q_commanded): its servo "
                "error cannot be measured"
            )
        self.q0 = np.array(state.q_commanded, dtype=float)
        s = self.settings
        # out towards the limit that has room for the move (and a tick's travel more)
        reach = s.amplitude + max(s.speeds) * self.period
        room_up = self.q_max - self.LIMIT_MARGIN - self.q0
        room_down = self.q0 - (self.q_min + self.LIMIT_MARGIN)
        for i in range(self.n):
            if room_up[i] < reach:
                if room_down[i] < reach:
                    raise CalibrationError(
                        f"A{i + 1} at {np.degrees(self.q0[i]):.1f} deg has no room for a move "
                        f"of {np.degrees(s.amplitude):.1f} deg within "
                        f"{np.degrees(self.LIMIT_MARGIN):.1f} deg of its limits: start further "
                        "from them"
                    )
                self.sense[i] = -1.0
        settle = max(1, round(s.settle_s / self.period))
        script = []  # (joint, speed index, direction 0 out / 1 back or None at rest, offsets)
        for i in range(self.n):
            a = self.sense[i] * s.amplitude
            for k, v in enumerate(s.speeds):
                out = stretch(a, v, s.ramp_s, self.period)
                far = out[-1]
                held_out, held_back = np.full(settle, far), np.zeros(settle)
                script += [(i, k, 0, out), (i, k, None, held_out),
                           (i, k, 1, far - out), (i, k, None, held_back)]  # fmt: skip
        self._script = script[::-1]
        self._tick = 0
        self._samples: list[float] = []

    def step(
        self, state: RobotState, kin: KinematicsSnapshot, sample: WrenchSample
    ) -> loop.Command:
        i, k, direction, offsets = self._script[-1]
        t = self._tick
        self.phase = f"A{i + 1} ({i + 1}/{self.n}) at {self.settings.speeds[k]:g} rad/s"
        if direction is not None:
            middle = (1.0 - self.settings.sample_fraction) / 2.0
            if middle * offsets.size <= t < (1.0 - middle) * offsets.size:
                self._samples.append(float(state.q_commanded[i] - state.q[i]))
        q = self.q0.copy()
        q[i] += offsets[t]
        self._tick += 1
        if self._tick >= offsets.size:
            self._script.pop()
            self._tick = 0
            if direction is not None:
                self.errors[k, i, direction] = np.mean(self._samples)
                self._samples = []
        return loop.Command(q)

    def lag(self) -> Array:
        """(speeds, joints): the half difference of the servo error at +v and at -v [rad], the
        part that turns with the motion (the arm's weight loads both ways alike)."""
        return self.sense * (self.errors[:, :, 0] - self.errors[:, :, 1]) / 2.0

    @property
    def finished(self) -> str | None:
        if hasattr(self, "_script") and not self._script:
            return "every joint moved"
        return None


def measure(robot: Any, source: Any, kinematics: Any, period: float,
            settings: LagSettings | None = None) -> LagResult:  # fmt: skip
    """Move every joint out and back at each speed and identify its servo lag, eq. (S5).

    Raises:
        CalibrationError: the robot or sensor failed, or it reports no executed command.
        KeyboardInterrupt: Ctrl-C or SIGTERM; the robot holds its last command.
    """
    settings = settings or LagSettings()
    limits = robot.robot_model.limits
    probe = LagProbe(limits.q_min.size, period, settings, limits.q_min, limits.q_max)
    with loop.sigterm_stops():
        outcome = loop.run(robot, source, kinematics, probe)
    if outcome.interrupted:
        raise KeyboardInterrupt(outcome.reason)
    if not outcome.ok or np.isnan(probe.errors).any():
        reason = outcome.reason.removeprefix("commander: ")
        raise CalibrationError(
            f"stopped at {probe.phase}: {reason}; the robot holds where it is and nothing was "
            "written"
        )
    lag = probe.lag()
    speeds = np.asarray(settings.speeds, dtype=float)
    c, d = model.servo_lag_fit(speeds, lag, settings.smoothing)
    return LagResult(np.minimum(c, MAX_SERVO_COULOMB_LAG), np.minimum(d, MAX_SERVO_VELOCITY_LAG),
                     speeds, lag, probe.q0)  # fmt: skip


def identify_on(bench: Bench, guide: GuideConfig, settings: LagSettings | None = None) -> LagResult:
    """Open the bench's plugins (the tool free), move the joints and identify their servo lag;
    the smoothing is the guide config's ``servo_lag_smoothing``."""
    settings = replace(settings or LagSettings(), smoothing=guide.hold.servo_lag_smoothing)
    return on_robot(bench, guide, lambda robot, source, kinematics, period: measure(
        robot, source, kinematics, period, settings))  # fmt: skip


def hold_values(result: LagResult) -> dict[str, list[float]]:
    """The ``[hold]`` values identified, as a guide config holds them: ``servo_lag_coulomb``
    [rad] and ``servo_lag_velocity`` [s]."""
    return {"servo_lag_coulomb": rounded(result.coulomb),
            "servo_lag_velocity": rounded(result.velocity)}  # fmt: skip


def report_text(result: LagResult) -> str:
    """The identification as a table, one row per joint."""
    names = result.joint_names or tuple(f"A{i + 1}" for i in range(result.coulomb.size))
    head = " | ".join(f"lag at {v:g} rad/s [mrad]" for v in result.speeds)
    rows = [f"| joint | Coulomb lag c [mrad] | velocity lag d [ms] | {head} |",
            "|---|---|---|" + "---|" * result.speeds.size]  # fmt: skip
    for i, name in enumerate(names):
        lags = " | ".join(f"{1e3 * x:.3f}" for x in result.lag[:, i])
        rows.append(f"| {name} | {1e3 * result.coulomb[i]:.3f} | {1e3 * result.velocity[i]:.2f} "
                    f"| {lags} |")  # fmt: skip
    return "\n".join(rows)


@dataclass
class LagRequest(HoldRequest):
    """Everything `hg calibrate --servo-lag` was asked (:class:`.hold.HoldRequest`)."""

    settings: LagSettings = field(default_factory=LagSettings)


def run_servo_lag(req: LagRequest) -> str:
    """Identify the servo lags and write the guide config that feeds them forward; returns
    the report. Nothing is written unless the identification succeeded."""

    def identify(guide: GuideConfig) -> Identified:
        result = identify_on(req.bench, guide, req.settings)
        how = "identified (hg calibrate --servo-lag)"
        units = {"servo_lag_coulomb": "rad", "servo_lag_velocity": "s"}
        return Identified(
            what="the servo lag identified by hg calibrate --servo-lag",
            table=report_text(result),
            lines={key: hold_line(key, v, units[key], how)
                   for key, v in hold_values(result).items()},  # fmt: skip
            report={
                "q_start": result.q_start.tolist(), "speeds": result.speeds.tolist(),
                "lag": result.lag.tolist(), "servo_lag_coulomb": result.coulomb.tolist(),
                "servo_lag_velocity": result.velocity.tolist(),
            },
        )

    return write_identified(req, "calibrate --servo-lag", identify)
