"""A simulated operator: what a person means to push the tool with, and the hand that does it.

Given time and the TCP pose it returns the hand's load on the tool (:class:`HandWrench`); the
simulation applies it. No clock, no physics: the same calls give the same loads. A scenario
(``configs/scenarios/*.toml``) is a list of phases:

- ``push``: force along a base direction until the TCP has moved ``target`` [m];
- ``tilt``: moment about a base axis (perpendicular to the tool axis) until the tool axis has
  tilted ``target`` [deg];
- ``spin``: moment about the tool axis until the tool has turned ``target`` [deg];
- ``rest``: hands off for ``duration`` [s].

The intention is human-like: the force ramps up over ``onset`` [s], tapers over the last
``approach`` of the way (a person slows down near the goal), is released over ``release`` [s];
it carries off-axis components (``off_axis`` times the main one, in a direction that wanders
slowly) and physiological tremor (``hand.tremor_band``, 8-12 Hz; ``tremor`` [N] or [N·m]).

That is the force the person intends. What reaches the tool is the hand's business
(:mod:`.hand`, the scenario's ``[hand]`` table): by default an ideal force source at the grip
point; with ``model = "compliant"`` a spring-damper arm whose force lags the intention, at a
contact point off the grip, with involuntary moments. docs/scenarios.md lists every field.
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from typing import Literal

import numpy as np
from numpy.typing import NDArray
from pydantic import Field, model_validator

from hgcli.api import Strict, Vec3, log_so3, norm

from .hand import Hand, HandConfig, HandWrench, Intent

__all__ = ["HandConfig", "HandWrench", "Operator", "Phase", "Scenario"]

Array = NDArray[np.float64]


class Phase(Strict):
    kind: Literal["push", "tilt", "spin", "rest"]
    direction: Vec3 = [0.0, 1.0, 0.0]
    magnitude: float = Field(15.0, ge=0.0, description="peak force [N] or moment [N m]")
    target: float = Field(0.0, ge=0.0, description="[m] for push, [deg] for tilt and spin")
    duration: float = Field(1.0, ge=0.0, description="length of a rest [s]")
    timeout: float = Field(30.0, gt=0.0, description="a move is released after this long [s]")
    onset: float = Field(0.5, ge=0.0, description="ramp-up of the force or moment [s]")
    release: float = Field(0.3, ge=0.0, description="ramp-down at the end of a move [s]")
    approach: float = Field(0.2, ge=0.0, le=1.0, description="fraction of the way to taper over")
    taper_floor: float = Field(0.35, ge=0.0, le=1.0, description="taper never below this")
    off_axis: float = Field(0.2, ge=0.0, le=1.0, description="wandering side component")
    off_axis_force: float = Field(0.0, ge=0.0, description="extra off-axis force for rotations [N]")
    tremor: float = Field(0.5, ge=0.0, description="tremor force amplitude [N]")
    tremor_moment: float = Field(0.01, ge=0.0, description="[N m]")
    record: bool = Field(False, description="emit a 'record' event when the phase ends")
    persist: float = Field(
        0.5,
        ge=0.0,
        description="push harder by this fraction per second while the tool does not move [1/s]",
    )

    @model_validator(mode="after")
    def _direction_has_a_length(self) -> Phase:
        """A move's direction is normalised: a zero one has none (the simulation blew up on
        it), and one beyond 1e6 overflows its squared norm."""
        length = math.hypot(*self.direction)
        if self.kind != "rest" and not 1e-6 <= length <= 1e6:
            raise ValueError(
                f"direction: length {length:g}, must be between 1e-6 and 1e6 (it is normalised)"
            )
        return self


class Scenario(Strict):
    name: str
    description: str = ""
    start_q_deg: list[float] | None = Field(
        None, min_length=1, description="start posture [deg] (used on an arm with as many joints)"
    )
    phases: list[Phase]
    settle: float = Field(0.5, ge=0.0, description="hands-off time before the first phase [s]")
    repeat: int = Field(1, ge=1, le=100000, description="play the phases this many times")
    hand: HandConfig = Field(
        default_factory=HandConfig, description="how the intended force reaches the tool"
    )


def _unit(v: Array) -> Array:
    return v / norm(v)


#: The wander's angular frequencies [rad/s], 2 pi (0.11, 0.17, 0.23) Hz, computed once.
_WANDER_OMEGA = 2 * np.pi * np.array([0.11, 0.17, 0.23])


def _off(events: tuple[str, ...], done: bool) -> Intent:
    """Hands off the tool: no force, no moment."""
    zero = np.zeros(3)
    return Intent(zero, zero, zero, zero, 0.0, False, events, done)


class Operator:
    """Plays a :class:`Scenario`; call :meth:`wrench` once per control period.

    Args:
        scenario: the phases and the ``[hand]`` table.
        seed: the random stream (tremor, wander, contact point); same seed, same hand.
        grip_in_tcp: the tool's grip point in the TCP frame [m] (default: at the TCP). Only
            the contact point's position and velocity depend on it, not the returned force or
            moment about the grip.
        hand: replaces the scenario's ``[hand]`` table (e.g. ``HandConfig.REALISTIC``).
    """

    def __init__(
        self,
        scenario: Scenario,
        seed: int = 0,
        grip_in_tcp: Sequence[float] | Array | None = None,
        hand: HandConfig | None = None,
    ) -> None:
        self.scenario = scenario
        self.hand_config = hand if hand is not None else scenario.hand
        self.hand = Hand(
            self.hand_config, seed, np.zeros(3) if grip_in_tcp is None else np.asarray(grip_in_tcp)
        )
        self.rng = np.random.default_rng(seed)
        self._index = -1
        self._phase_start = scenario.settle
        self._release_start: float | None = None
        self._release_level = 0.0
        self._start_pose: tuple[Array, Array] | None = None
        self._effort = 0.0
        self._last_progress = (0.0, 0.0)
        self._tremor_f = self._tremor_terms()
        self._tremor_m = self._tremor_terms()
        self._wander = self.rng.normal(size=(3, 3))
        self._wander_phase = self.rng.uniform(0, 2 * np.pi, size=3)
        self._units: dict[int, Array] = {}  # id of a phase -> its unit direction

    def _tremor_terms(self) -> list[tuple[float, float, Array]]:
        terms = []
        low, high = self.hand_config.tremor_band
        for _ in range(3):
            hz = self.rng.uniform(low, high)
            terms.append((hz, self.rng.uniform(0, 2 * np.pi), _unit(self.rng.normal(size=3))))
        return terms

    @staticmethod
    def _tremor(t: float, terms: list[tuple[float, float, Array]], amplitude: float) -> Array:
        """amplitude / sqrt(len(terms)) * sum of sin(2 pi hz t + phase) * direction.

        Per axis on Python floats (numpy's sin kept): the element-wise arithmetic of the
        3-vector form, accumulated from 0.0 in the same order, bit for bit (the old form is
        the oracle of tests/test_sim_speed_equivalence.py)."""
        x = y = z = 0.0
        for hz, phase, direction in terms:
            s = float(np.sin(2 * np.pi * hz * t + phase))
            dx, dy, dz = direction.tolist()
            x, y, z = x + s * dx, y + s * dy, z + s * dz
        a = amplitude / math.sqrt(len(terms))
        return np.array([a * x, a * y, a * z])

    def _off_axis_direction(self, t: float, main: Array) -> Array:
        # A direction perpendicular to the main one that wanders slowly (0.1-0.3 Hz).
        v = self._wander @ np.sin(_WANDER_OMEGA * t + self._wander_phase)
        v = v - np.dot(v, main) * main
        n = norm(v)
        return v / n if n > 1e-9 else np.zeros(3)

    def _direction(self, phase: Phase) -> Array:
        """The phase's unit direction (read-only), computed once per phase."""
        key = id(phase)
        unit = self._units.get(key)
        if unit is None:
            unit = _unit(np.asarray(phase.direction, dtype=float))
            unit.setflags(write=False)
            self._units[key] = unit
        return unit

    @property
    def phase(self) -> Phase | None:
        phases = self.scenario.phases
        if 0 <= self._index < len(phases) * self.scenario.repeat:
            return phases[self._index % len(phases)]
        return None

    def progress(self, phase: Phase, p_tcp: Array, R_tcp: Array) -> float:
        """How far the current phase has got, in its target's unit."""
        assert self._start_pose is not None
        p0, R0 = self._start_pose
        if phase.kind == "push":
            return float(np.dot(p_tcp - p0, self._direction(phase)))
        if phase.kind == "tilt":
            return float(np.degrees(np.arccos(np.clip(np.dot(R0[:, 2], R_tcp[:, 2]), -1, 1))))
        if phase.kind == "spin":
            return float(np.degrees(abs(np.dot(log_so3(R_tcp @ R0.T), R_tcp[:, 2]))))
        return 0.0

    def wrench(self, t: float, p_tcp: Array, R_tcp: Array) -> HandWrench:
        """The hand's load on the tool at time t [s], TCP pose in the base frame [m]."""
        return self.hand.apply(t, p_tcp, R_tcp, self._intent(t, p_tcp, R_tcp))

    def _intent(self, t: float, p_tcp: Array, R_tcp: Array) -> Intent:
        events: list[str] = []
        if self._index < 0:
            if t < self.scenario.settle:
                return _off((), False)
            self._start(0, t, p_tcp, R_tcp)
        phase = self.phase
        if phase is None:
            return _off((), True)
        elapsed = t - self._phase_start
        if phase.kind == "rest":
            if elapsed >= phase.duration:
                events += self._finish(phase, t, p_tcp, R_tcp)
            return _off(tuple(events), self.phase is None)

        if phase.kind == "spin":
            main = R_tcp[:, 2] * np.sign(np.dot(phase.direction, [0, 0, 1]) or 1.0)
        else:
            main = self._direction(phase)
        done_so_far = self.progress(phase, p_tcp, R_tcp)
        remaining = phase.target - done_so_far
        if self._release_start is None:
            level = min(1.0, elapsed / phase.onset) if phase.onset > 0 else 1.0
            hold = level
            zone = phase.approach * phase.target
            # A person whose push does not move the tool pushes harder.
            t_prev, prog_prev = self._last_progress
            dt = t - t_prev
            if dt > 0:
                rate = (done_so_far - prog_prev) / dt
                stalled = abs(rate) < 0.002 * max(phase.target, 1e-9)
                if stalled and elapsed > phase.onset:
                    self._effort = min(1.0, self._effort + phase.persist * dt)
                self._last_progress = (t, done_so_far)
            if zone > 0:
                floor = min(1.0, phase.taper_floor + self._effort)
                level *= min(1.0, max(floor, remaining / zone))
            if remaining <= 0.0 or elapsed >= phase.timeout:
                self._release_start, self._release_level = t, level
        if self._release_start is not None:
            r = (t - self._release_start) / phase.release if phase.release > 0 else 1.0
            level = self._release_level * max(0.0, 1.0 - r)
            hold = max(0.0, 1.0 - r)
            if r >= 1.0:
                events += self._finish(phase, t, p_tcp, R_tcp)
                return _off(tuple(events), self.phase is None)
        main_value = phase.magnitude * level
        side = self._off_axis_direction(t, main)
        tremor = phase.tremor if self.hand_config.tremor is None else self.hand_config.tremor
        shake = self._tremor(t, self._tremor_f, tremor)
        level_shake = level * shake  # the tremor force, once
        if phase.kind == "push":
            intended = main * main_value + side * phase.off_axis * main_value
            ideal = intended + level_shake
            moment = level * self._tremor(t, self._tremor_m, phase.tremor_moment)
        else:
            moment = main * main_value + side * phase.off_axis * main_value
            moment = moment + level * self._tremor(t, self._tremor_m, phase.tremor_moment)
            intended = level * (side * phase.off_axis_force)
            ideal = level * (side * phase.off_axis_force + shake)
        return Intent(intended, level_shake, ideal, moment, hold, True, tuple(events), False)

    def _start(self, index: int, t: float, p_tcp: Array, R_tcp: Array) -> None:
        self._index = index
        self._phase_start = t
        self._release_start = None
        self._start_pose = (p_tcp.copy(), R_tcp.copy())
        self._effort = 0.0
        self._last_progress = (t, 0.0)

    def _finish(self, phase: Phase, t: float, p_tcp: Array, R_tcp: Array) -> list[str]:
        self._start(self._index + 1, t, p_tcp, R_tcp)
        return ["record"] if phase.record else []
