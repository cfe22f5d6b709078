"""`hg calibrate --joint-stiffness`: each joint's stiffness, with the tool held in a fixture.

The operator clamps the tool (a vice, a fixture plate: anything much stiffer than the arm, about
1e4 N/m at the TCP of an iiwa) with the robot holding still. Then, for each joint in turn, its
motor is stepped up and down by a few milliradians around where it is (smoothstep ramps, the
other joints held by the robot's servo); at each rest the motor-side positions and the
transmission torques are averaged. Eq. (S2) of :mod:`hgcli.core.stiffness` turns the
differences into the joints' stiffness.

Safety: the steps are sized for a torque (``step_torque``, 15 N·m by default, a tenth of what a
small joint of an iiwa carries) from the stiffness the guide config assumes; the first step is
checked before any other: if the stepped joint's torque barely changes, the tool is not clamped
(the arm moved instead) and the procedure stops, the robot holding where it is (one step,
about a milliradian, from where it started).
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass, field

import numpy as np
from numpy.typing import NDArray

from hgcli import loop
from hgcli.config import MAX_SERVO_STIFFNESS, GuideConfig
from hgcli.core import stiffness as model
from hgcli.core.snapshot import KinematicsSnapshot
from hgcli.kinematics import Kinematics
from hgcli.plugin_api import RobotDriver, RobotState, WrenchSample, WrenchSource

from .errors import CalibrationError
from .hold import Bench, HoldRequest, Identified, hold_line, on_robot, rounded, write_identified

Array = NDArray[np.float64]

#: The stepped joint's torque must change by at least this fraction of K_nominal * step: less
#: means the link side moved with the motor (no fixture, or a loose one).
MIN_CLAMPED_RESPONSE = 0.3


class NotClampedError(CalibrationError):
    """The first step moved the arm instead of winding the joint: no rigid fixture."""


@dataclass(frozen=True)
class StiffnessSettings:
    """How the joints are stepped.

    Attributes:
        step_torque: the torque a step should wind into a joint of the nominal stiffness
            [N·m]; the step is step_torque / K_nominal [rad] (up and down: twice that apart).
        ramp_s, settle_s, average_s: ramp time of each step, the wait at rest, the sampling [s].
        length_scale: the reach that weighs a metre of TCP error against a radian [m].
    """

    step_torque: float = 15.0
    ramp_s: float = 0.3
    settle_s: float = 0.5
    average_s: float = 0.5
    length_scale: float = 0.8


@dataclass
class StiffnessResult:
    """What the procedure measured and identified."""

    fit: model.StiffnessFit
    steps: list[model.FixtureStep]
    step_rad: Array
    q_clamped: Array
    nominal: Array
    joint_names: tuple[str, ...] = ()

    @property
    def servo_stiffness(self) -> Array:
        """Eq. (S3): each joint's position servo from its own step [N·m/rad] (inf: no give,
        or steps made without their commands)."""
        if any(s.d_command is None for s in self.steps):
            return np.full(len(self.steps), np.inf)
        own = [(s.d_command[i], s.d_theta[i], s.d_tau[i]) for i, s in enumerate(self.steps)]
        d_command, d_theta, d_tau = np.array(own, dtype=float).T
        return model.servo_stiffness(d_command, d_theta, d_tau)


@dataclass
class _Rest:
    q: list[Array] = field(default_factory=list)
    tau: list[Array] = field(default_factory=list)

    def mean(self) -> tuple[Array, Array]:
        return np.mean(self.q, axis=0), np.mean(self.tau, axis=0)


def plan(n: int, step: Array, settings: StiffnessSettings, period: float) -> list[tuple]:
    """The script: (phase, joint, offset from / to [rad per joint], ticks), in order."""
    ramp = max(1, round(settings.ramp_s / period))
    settle = max(1, round(settings.settle_s / period))
    average = max(2, round(settings.average_s / period))
    script: list[tuple] = []
    zero = np.zeros(n)
    for i in range(n):
        up, down = zero.copy(), zero.copy()
        up[i], down[i] = step[i], -step[i]
        script += [
            ("ramp", i, zero, up, ramp),
            ("settle", i, up, up, settle),
            ("up", i, up, up, average),
            ("ramp", i, up, down, 2 * ramp),
            ("settle", i, down, down, settle),
            ("down", i, down, down, average),
            ("ramp", i, down, zero, ramp),
        ]
    return script


class StiffnessProbe:
    """A commander (:class:`hgcli.loop.Commander`) that steps each joint's motor and averages
    the readings at each rest; :attr:`steps` grows by one per joint."""

    def __init__(
        self, kinematics: Kinematics, nominal: Array, period: float, settings: StiffnessSettings
    ) -> None:
        self.kinematics, self.period, self.settings = kinematics, period, settings
        self.nominal = np.asarray(nominal, dtype=float)
        self.step_rad = settings.step_torque / self.nominal
        self.steps: list[model.FixtureStep] = []
        self.phase = "the start"
        self._rest = {"up": _Rest(), "down": _Rest()}

    def start(self, state: RobotState, kin: KinematicsSnapshot, sample: WrenchSample) -> None:
        self.q0 = np.array(state.q if state.q_commanded is None else state.q_commanded)
        self.J = kin.J_base_tcp.copy()
        self._script = plan(self.q0.size, self.step_rad, self.settings, self.period)
        self._script.reverse()
        self._in = 0
        self.total_ticks = sum(s[-1] for s in self._script)

    def step(
        self, state: RobotState, kin: KinematicsSnapshot, sample: WrenchSample
    ) -> loop.Command:
        what, i, a, b, n = self._script[-1]
        self._in += 1
        self.phase = f"A{i + 1} ({i + 1}/{self.q0.size}): {what}"
        if what == "ramp":
            s = self._in / n
            offset = a + (b - a) * (s * s * (3.0 - 2.0 * s))
        else:
            offset = a
            if what in self._rest:
                self._rest[what].q.append(np.asarray(state.q, dtype=float))
                self._rest[what].tau.append(np.asarray(state.tau_measured, dtype=float))
        if self._in >= n:
            self._script.pop()
            self._in = 0
            if what == "down":
                self._finish_joint(i)
        return loop.Command(self.q0 + offset)

    def _finish_joint(self, i: int) -> None:
        (q_up, t_up), (q_dn, t_dn) = self._rest["up"].mean(), self._rest["down"].mean()
        self._rest = {"up": _Rest(), "down": _Rest()}
        d_command = np.zeros(self.q0.size)
        d_command[i] = 2.0 * self.step_rad[i]  # from the "down" rest to the "up" one (plan)
        step = model.FixtureStep(self.J, q_up - q_dn, t_up - t_dn, d_command)
        if not self.steps:  # the first step decides whether the tool is clamped at all
            wound = abs(step.d_tau[i])
            expected = self.nominal[i] * abs(step.d_theta[i])
            if not wound >= MIN_CLAMPED_RESPONSE * expected:
                raise NotClampedError(
                    f"stepping A{i + 1} by {2e3 * self.step_rad[i]:.2f} mrad changed its torque by "
                    f"{wound:.2f} N·m, expected about {expected:.1f}: the tool is not held in "
                    "a fixture; clamp it and run again"
                )
        self.steps.append(step)

    @property
    def finished(self) -> str | None:
        if hasattr(self, "_script") and not self._script:
            return "every joint stepped"
        return None


def measure(
    robot: RobotDriver,
    source: WrenchSource,
    kinematics: Kinematics,
    nominal: Sequence[float] | Array,
    period: float,
    settings: StiffnessSettings | None = None,
    sinks: Sequence[loop.Sink] = (),
) -> StiffnessResult:
    """Step every joint with the tool clamped and identify the joints' stiffness.

    The robot and the source must be open; the source is read every tick (the loop's stale
    watchdog), its wrench is not used.

    Raises:
        NotClampedError: the first step found no fixture; the robot holds where it is.
        CalibrationError: the robot or sensor failed, or the fit is not determined.
        KeyboardInterrupt: Ctrl-C or SIGTERM; the robot holds its last command.
    """
    settings = settings or StiffnessSettings()
    probe = StiffnessProbe(kinematics, np.asarray(nominal, dtype=float), period, settings)
    # The fixture's wrench passes through the sensor: no hand-force watchdog; the following
    # error (the motor-side TCP against its command) still stops a runaway.
    watchdog = loop.Watchdog(stale_wrench_s=0.25, max_hand_force=math.inf, max_hand_torque=math.inf)
    with loop.sigterm_stops():
        outcome = loop.run(robot, source, kinematics, probe, sinks, watchdog=watchdog)
    if outcome.interrupted:
        raise KeyboardInterrupt(outcome.reason)
    if not outcome.ok or len(probe.steps) != probe.q0.size:
        reason = outcome.reason.removeprefix("commander: ")
        if "not held in a fixture" in reason:
            raise NotClampedError(f"{reason}; the robot holds where it is, nothing was written")
        raise CalibrationError(
            f"stopped at {probe.phase}: {reason}; the robot holds where it is and nothing was "
            "written"
        )
    try:
        fit = model.identify(probe.steps, settings.length_scale)
    except ValueError as err:
        raise CalibrationError(f"joint stiffness: {err}; nothing was written") from err
    return StiffnessResult(fit, probe.steps, probe.step_rad, probe.q0, probe.nominal)


def identify_on(
    bench: Bench, guide: GuideConfig, settings: StiffnessSettings | None = None
) -> StiffnessResult:
    """Open the bench's plugins (the tool clamped: its ``robot_options`` say how on a
    simulator), step the joints and identify their stiffness; the nominal stiffness is the
    guide config's."""
    from hgcli import session

    def run(robot: RobotDriver, source: WrenchSource, kinematics: Kinematics,
            period: float) -> StiffnessResult:  # fmt: skip
        nominal = session.joint_stiffness(guide, robot.robot_model.limits)
        return measure(robot, source, kinematics, nominal, period, settings)

    return on_robot(bench, guide, run)


def hold_values(result: StiffnessResult) -> dict[str, list[float]]:
    """The ``[hold]`` values identified, as a guide config holds them: ``joint_stiffness`` and
    ``servo_stiffness`` (a servo without give as the config's largest value) [N·m/rad]."""
    return {
        "joint_stiffness": rounded(result.fit.stiffness),
        "servo_stiffness": rounded(min(k, MAX_SERVO_STIFFNESS) for k in result.servo_stiffness),
    }


def report_text(result: StiffnessResult, joint_names: Sequence[str]) -> str:
    """The identification as a table: nominal, identified, standard error, change."""
    rows = [
        f"{'joint':<6} {'nominal':>10} {'identified':>11} {'std':>8} {'change':>8} {'servo':>10}"
    ]
    for name, k0, k, s, ks in zip(
        joint_names, result.nominal, result.fit.stiffness, result.fit.stiffness_std,
        result.servo_stiffness, strict=True,
    ):  # fmt: skip
        rows.append(
            f"{name:<6} {k0:>10.0f} {k:>11.0f} {s:>8.0f} {100 * (k / k0 - 1):>+7.1f}% {ks:>10.0f}"
        )
    rows.append(
        f"steps of {1e3 * float(np.max(result.step_rad)):.2f} mrad at most; residual "
        f"{1e6 * result.fit.residual_rms:.2f} urad RMS; condition number {result.fit.condition:.1f}"
    )
    return "\n".join(rows)


@dataclass
class StiffnessRequest(HoldRequest):
    """Everything `hg calibrate --joint-stiffness` was asked (:class:`.hold.HoldRequest`)."""

    settings: StiffnessSettings = field(default_factory=StiffnessSettings)


def run_stiffness(req: StiffnessRequest) -> str:
    """Identify the joints' stiffness and write the guide config that uses it; returns the
    report. Nothing is written unless the identification succeeded.

    Raises:
        NotClampedError, CalibrationError: the identification failed (nothing written).
        ConfigError: the guide config is invalid.
    """

    def identify(guide: GuideConfig) -> Identified:
        result = identify_on(req.bench, guide, req.settings)
        names = result.joint_names or tuple(f"A{i + 1}" for i in range(result.nominal.size))
        how = "identified (hg calibrate --joint-stiffness)"
        values = hold_values(result)
        return Identified(
            what="the joint stiffness identified by hg calibrate --joint-stiffness",
            where=f", tool clamped at q = [{', '.join(f'{v:.4f}' for v in result.q_clamped)}] rad",
            table=report_text(result, names),
            lines={key: hold_line(key, v, "N·m/rad", how) for key, v in values.items()},
            report={
                "q_clamped": result.q_clamped.tolist(),
                "step_rad": result.step_rad.tolist(),
                "nominal": result.nominal.tolist(),
                "joint_stiffness": result.fit.stiffness.round(1).tolist(),
                "joint_stiffness_std": result.fit.stiffness_std.round(1).tolist(),
                "servo_stiffness": [  # JSON has no inf: null for a servo without error
                    None if np.isinf(k) else round(float(k), 1) for k in result.servo_stiffness
                ],
                "residual_rms_rad": result.fit.residual_rms,
                "condition": result.fit.condition,
            },
        )

    return write_identified(req, "calibrate --joint-stiffness", identify)
