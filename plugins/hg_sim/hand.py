"""The operator's hand: how the force a person means to apply reaches the tool.

The scenario (:mod:`.operator`) says what the person intends: a force (and, for tilts and
spins, a moment) that ramps, tapers and is released. This module says what the tool feels.

``model = "ideal"`` (the default): the hand is a force source at the grip point; the tool feels
the intended force plus tremor, exactly as before the hand model existed.

``model = "compliant"``: the arm couples to the tool through a spring-damper (the arm's
compliance, 0.2-1 N/mm) acting at the contact point c on the tool. The hand, of mass m, is
driven by the muscles' force u, which follows the intended force f with a first-order lag
(regulation time tau)::

    tau du/dt = f - u
    m dv_h/dt = u - F
    F = k (x_h - c) + d (v_h - c_dot),   d = 2 zeta sqrt(k m)

F [N] is the force on the tool. At steady state (hand and tool at constant speed) F = u = f;
after a change of f, F lags by about tau and, for zeta < 1, rings at sqrt(k/m) / (2 pi) Hz
(3.6 Hz for 500 N/m and 1 kg). The contact point's velocity is the finite difference of its
position over the call period. Tremor is added to F (its amplitude is quoted as a force).

The contact point is off the grip point by ``contact_offset`` (TCP frame) and its centre of
pressure wanders (``wander``, low-passed noise); the hand also twists the tool involuntarily
(``involuntary_moment``, low-passed noise in the TCP frame, ramped in and out with the grip).
The moment returned is about the grip point: couple + (contact - grip) x F.

Left out: the wrist's rotational compliance (intended moments are an ideal couple), the
dependence of arm stiffness on force and posture, reaction delays, friction at the contact.
"""

from __future__ import annotations

import math
from typing import ClassVar, Literal, NamedTuple

import numpy as np
from numpy.typing import NDArray
from pydantic import Field, field_validator

from hgcli.api import Strict, Vec3, cross, norm

Array = NDArray[np.float64]

MAX_CONTACT_OFFSET = 0.03
"""Largest fixed contact offset [m]: 'the centre of pressure of a grip is uncertain by
centimetres' (specs/iiwa-sensing-and-errors.md, The hand)."""

MAX_SUBSTEP = 5e-4
"""The hand's dynamics are integrated in steps of at most this [s] between two calls."""

_HAND_STREAM = 0x68616E64
"""Mixed into the seed: the hand's random numbers never touch the scenario's stream."""


def _readonly_zeros() -> Array:
    z = np.zeros(3)
    z.setflags(write=False)
    return z


_ZERO = _readonly_zeros()


class HandWrench(NamedTuple):
    """What the operator's hand does to the tool during one control period (base frame).

    ``force`` acts at ``contact``; ``moment`` is the same load taken about the grip point
    (``couple + (contact - grip) x force``), so applying (force, moment) at the grip and
    applying (force, couple) at the contact are the same load.
    """

    force: Array  # [N], the force on the tool
    moment: Array  # [N·m], about the grip point
    events: tuple[str, ...]
    done: bool
    contact: Array = _ZERO  # [m], the point the force acts at (truth only, never the controller)
    couple: Array = _ZERO  # [N·m], the pure moment of the hand (about the contact)
    intended: Array = _ZERO  # [N], the force the person means to apply (tremor excluded)
    on_tool: bool = False  # the hand touches the tool


class Intent(NamedTuple):
    """What the scenario asks of the hand at one instant (base frame)."""

    force: Array  # [N], intended force, tremor excluded
    tremor: Array  # [N], tremor force
    ideal: Array  # [N], the force an ideal hand applies (intended + tremor)
    moment: Array  # [N·m], intended moment and moment tremor (a couple)
    hold: float  # 0..1: how firmly the hand holds (ramps in over onset, out over release)
    on_tool: bool
    events: tuple[str, ...]
    done: bool


class HandConfig(Strict):
    """The ``[hand]`` table of a scenario. Defaults reproduce the ideal force source.

    ``REALISTIC`` (also :meth:`realistic`) is the set a realistic simulation switches on.
    """

    REALISTIC: ClassVar[HandConfig]

    model: Literal["ideal", "compliant"] = Field(
        "ideal", description="ideal force source, or the compliant arm; realistic: compliant"
    )
    stiffness: float = Field(
        500.0,
        gt=0.0,
        le=5000.0,
        description="arm stiffness k [N/m]; 200-1000 (spec: 0.2-1 N/mm); realistic 500",
    )
    mass: float = Field(
        1.0, ge=0.2, le=10.0, description="hand and forearm mass m [kg]; 0.5-2 assumed; 1"
    )
    damping_ratio: float = Field(
        0.7,
        gt=0.0,
        le=3.0,
        description="zeta of the arm's spring-damper; 0.3-1 assumed; 0.7 (1 = critical)",
    )
    regulation_time: float = Field(
        0.15,
        gt=0.0,
        le=2.0,
        description="tau of the person's force regulation [s]; 0.1-0.2 assumed; 0.15",
    )
    contact_offset: Vec3 | float = Field(
        0.0,
        description=(
            "contact point off the grip point [m]: a vector in the TCP frame, or a distance "
            "in a direction set by the seed; 0-0.03 (spec); realistic 0.015"
        ),
    )
    wander: float = Field(
        0.0,
        ge=0.0,
        le=0.01,
        description="RMS wander of the contact point [m] (bounded at 2x); 0-10 mm assumed; 5 mm",
    )
    wander_time: float = Field(
        2.0, gt=0.0, le=60.0, description="time scale of the wander [s]; 1-5 assumed; 2"
    )
    involuntary_moment: float = Field(
        0.0,
        ge=0.0,
        le=1.0,
        description="RMS involuntary hand moment [N·m]; 0.1-0.5 (spec); realistic 0.2",
    )
    involuntary_time: float = Field(
        0.5, gt=0.0, le=60.0, description="time scale of the involuntary moment [s]; 0.5 assumed"
    )
    tremor_band: list[float] = Field(
        [8.0, 12.0],
        min_length=2,
        max_length=2,
        description="tremor frequencies [Hz], low and high; 8-12 (spec)",
    )
    tremor: float | None = Field(
        None,
        ge=0.0,
        description="tremor amplitude [N] for every phase; unset: each phase's own (0.5, spec)",
    )

    @field_validator("contact_offset")
    @classmethod
    def _offset_within_reach(cls, value: list[float] | float) -> list[float] | float:
        size = abs(value) if isinstance(value, float) else math.sqrt(sum(v * v for v in value))
        if isinstance(value, float) and value < 0.0:
            raise ValueError("a distance must be >= 0")
        if size > MAX_CONTACT_OFFSET:
            raise ValueError(f"{size:.4g} m is more than {MAX_CONTACT_OFFSET} m off the grip")
        return value

    @field_validator("tremor_band")
    @classmethod
    def _band_ordered(cls, value: list[float]) -> list[float]:
        low, high = value
        if not 0.0 < low <= high:
            raise ValueError("must be [low, high] with 0 < low <= high [Hz]")
        return value

    @property
    def damping(self) -> float:
        """d = 2 zeta sqrt(k m) [N·s/m]."""
        return 2.0 * self.damping_ratio * math.sqrt(self.stiffness * self.mass)

    @classmethod
    def realistic(cls) -> HandConfig:
        """The realistic hand: compliant, 1.5 cm off the grip, wandering, twisting."""
        return cls.REALISTIC


HandConfig.REALISTIC = HandConfig(
    model="compliant",
    stiffness=500.0,
    mass=1.0,
    damping_ratio=0.7,
    regulation_time=0.15,
    contact_offset=0.015,
    wander=0.005,
    wander_time=2.0,
    involuntary_moment=0.2,
    involuntary_time=0.5,
    tremor_band=[8.0, 12.0],
)


class LowPassNoise:
    """Gaussian noise through a first-order low pass (Ornstein-Uhlenbeck), per axis.

    x(t + dt) = a x(t) + sqrt(1 - a^2) sigma n,  a = exp(-dt / T): exact for any dt, and
    stationary from the first sample (std ``sigma`` per axis, correlation time ``T`` [s]).
    """

    def __init__(self, sigma: float, time_scale: float, rng: np.random.Generator) -> None:
        self.sigma = sigma
        self.time_scale = time_scale
        self.rng = rng
        self.x = sigma * rng.normal(size=3)
        self.t: float | None = None

    def at(self, t: float) -> Array:
        if self.t is not None and t > self.t:
            a = math.exp(-(t - self.t) / self.time_scale)
            self.x = a * self.x + math.sqrt(1.0 - a * a) * self.sigma * self.rng.normal(size=3)
        if self.t is None or t > self.t:
            self.t = t
        return self.x


class Hand:
    """Turns the scenario's :class:`Intent` into the load on the tool; keeps the hand's state.

    Args:
        cfg: the hand's parameters.
        seed: the operator's seed (the hand draws from its own stream of it).
        grip_in_tcp: the tool's grip point in the TCP frame [m].
    """

    def __init__(self, cfg: HandConfig, seed: int, grip_in_tcp: Array) -> None:
        self.cfg = cfg
        self.grip_in_tcp = np.asarray(grip_in_tcp, dtype=float)
        streams = np.random.SeedSequence([_HAND_STREAM, seed]).spawn(3)
        direction = np.random.default_rng(streams[0]).normal(size=3)
        if isinstance(cfg.contact_offset, float):
            self.offset_in_tcp = cfg.contact_offset * direction / norm(direction)
        else:
            self.offset_in_tcp = np.asarray(cfg.contact_offset, dtype=float)
        root3 = math.sqrt(3.0)
        self._wander = LowPassNoise(
            cfg.wander / root3, cfg.wander_time, np.random.default_rng(streams[1])
        )
        self._twist = LowPassNoise(
            cfg.involuntary_moment / root3, cfg.involuntary_time, np.random.default_rng(streams[2])
        )
        self._off_grip = bool(np.any(self.offset_in_tcp) or cfg.wander > 0.0)
        self._twists = cfg.involuntary_moment > 0.0
        self._damping = cfg.damping  # d = 2 zeta sqrt(k m), once
        # The compliant arm's state: spring stretch x_h - c, hand velocity, muscle force.
        self._touching = False
        self._stretch = np.zeros(3)
        self._v_hand = np.zeros(3)
        self._muscle = np.zeros(3)
        self._anchor: tuple[float, Array, Array] | None = None  # t, position, velocity

    def wander_in_tcp(self, t: float) -> Array:
        """The centre of pressure's drift from the fixed offset [m], bounded at 2x its RMS."""
        w = self._wander.at(t)
        bound = 2.0 * self.cfg.wander
        n = norm(w)
        return w * (bound / n) if n > bound else w

    def apply(self, t: float, p_tcp: Array, R_tcp: Array, intent: Intent) -> HandWrench:
        """The hand's load on the tool at time t [s] for the TCP pose (base frame)."""
        p_grip = p_tcp + R_tcp @ self.grip_in_tcp
        if self.cfg.model == "ideal":
            force = intent.ideal
        else:
            v_anchor, dt = self._track(t, p_grip + R_tcp @ self.offset_in_tcp)
            force = self._regulate(dt, v_anchor, intent) + intent.tremor
        couple = intent.moment
        if self._twists and intent.on_tool:
            couple = couple + intent.hold * (R_tcp @ self._twist.at(t))
        if self._off_grip:
            lever = R_tcp @ (self.offset_in_tcp + self.wander_in_tcp(t))  # contact - grip
            moment = couple + cross(lever, force)
        else:
            lever, moment = np.zeros(3), couple
        return HandWrench(
            force, moment, intent.events, intent.done, p_grip + lever, couple, intent.force,
            intent.on_tool,
        )  # fmt: skip

    def _track(self, t: float, anchor: Array) -> tuple[Array, float]:
        """The velocity [m/s] of the tool's point under the hand (finite difference over the
        call period) and the time since the last call [s]."""
        if self._anchor is None:
            velocity, dt = np.zeros(3), 0.0
        else:
            t_prev, p_prev, v_prev = self._anchor
            dt = max(0.0, t - t_prev)
            velocity = (anchor - p_prev) / dt if dt > 0.0 else v_prev
        self._anchor = (t, anchor.copy(), velocity)
        return velocity, dt

    def _regulate(self, dt: float, v_anchor: Array, intent: Intent) -> Array:
        """Advance the compliant arm by dt [s]; the spring-damper's force on the tool [N]."""
        cfg = self.cfg
        k, m, d = cfg.stiffness, cfg.mass, self._damping
        if not intent.on_tool:
            self._touching = False
            return np.zeros(3)
        if not self._touching:
            # The hand closes on the tool: spring relaxed, hand moving with the tool.
            self._touching = True
            self._stretch = np.zeros(3)
            self._v_hand = v_anchor.copy()
            self._muscle = np.zeros(3)
        elif dt > 0.0:
            n = max(1, math.ceil(dt / MAX_SUBSTEP - 1e-9))
            h = dt / n
            follow = 1.0 - math.exp(-h / cfg.regulation_time)
            # Semi-implicit Euler; the anchor moves at v_anchor meanwhile. Per axis on Python
            # floats: the element-wise arithmetic of the 3-vector form (kept as the oracle in
            # tests/test_sim_speed_equivalence.py), in the same order, without numpy's per-call
            # cost on three values.
            muscle, stretch, v_hand, force = [], [], [], []
            for f, u, x, v, va in zip(intent.force.tolist(), self._muscle.tolist(),
                                      self._stretch.tolist(), self._v_hand.tolist(),
                                      v_anchor.tolist(), strict=True):
                for _ in range(n):
                    u = u + follow * (f - u)
                    spring = k * x + d * (v - va)
                    v = v + h * (u - spring) / m
                    x = x + h * (v - va)
                muscle.append(u)
                stretch.append(x)
                v_hand.append(v)
                force.append(k * x + d * (v - va))  # the spring-damper's force, as below
            self._muscle = np.array(muscle)
            self._stretch = np.array(stretch)
            self._v_hand = np.array(v_hand)
            return np.array(force)
        return k * self._stretch + d * (self._v_hand - v_anchor)
