"""The control law's parameters, one frozen dataclass per stage of :mod:`hgcli.core.controller`.

:class:`ControlParams` composes them; each stage function reads only its own object:

- :class:`GroupParams`: stage 3, the motion groups (with the :class:`AxisLock`);
- :class:`AdmittanceParams`: stage 4, the dead-band admittance, speed caps, acceleration bounds;
- :class:`HoldParams`: stage 5, the pose-hold feedback;
- :class:`IkParams`: stage 6, eq. (21) with its damping, joint-speed and joint-range limits;
- :class:`FeedforwardParams`: stage 7, the elastic deflection feed-forward (``None``: off).

Stages 1-2 (compensation, grip point) read ``tool`` and ``grip_in_sensor`` directly. The joint
arrays (``q_min``, ``q_max``, ``qdot_max``, ``joint_stiffness``) have one entry per joint of the
robot the limits came from. Units are SI throughout. ``hgcli.session.control_params`` builds
the whole from the validated ``GuideConfig``.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from enum import StrEnum
from typing import Literal

import numpy as np
from numpy.typing import NDArray

from hgcli.core.compensation import ToolParameters

Array = NDArray[np.float64]


class Mode(StrEnum):
    """How the hand wrench chooses the motion."""

    PRECISION = "precision"  # the paper: one base axis + (tilt or spin), eq. (4), (11)
    EXCLUSIVE = "exclusive"  # one of the three groups at a time, priority spin > tilt > translate
    FREE = "free"  # conventional 6-axis admittance, every axis moves with its component


@dataclass(frozen=True)
class AxisLock:
    """Which axes the hand may move, before the motion groups choose among them.

    Attributes:
        mask: x, y, z, rx, ry, rz: 1 free, 0 locked.
        in_tool: the mask is given in the TCP frame instead of the base frame.
        R_base_user: the mask is given in this user frame (overrides ``in_tool``).
    """

    mask: Array = field(default_factory=lambda: np.ones(6))
    in_tool: bool = False
    R_base_user: Array | None = None


@dataclass(frozen=True)
class GroupParams:
    """Stage 3, the motion groups, eq. (4), (7)-(11).

    Attributes:
        mode: how the hand wrench chooses the motion.
        hysteresis: a rival axis or group must exceed the current one by this fraction.
        switch_dwell: ... and win this long in a row before it takes over [s].
        axis_lock: the axes the hand may move at all.
    """

    mode: Mode = Mode.PRECISION
    hysteresis: float = 0.0
    switch_dwell: float = 0.0  # [s]
    axis_lock: AxisLock = field(default_factory=AxisLock)


@dataclass(frozen=True)
class Deadband:
    """Eq. (18)/(19) parameters: threshold f_r [N] or tau_r [N·m]; damping b or beta."""

    threshold: float
    damping: float


@dataclass(frozen=True)
class AdmittanceParams:
    """Stage 4, the dead-band admittance, eq. (18)-(19), then the twist limits.

    Attributes:
        translation: f_r [N] and b [N·s/m] of eq. (18).
        rotation: tau_r [N·m] and beta [N·m·s/rad] of eq. (19).
        max_tcp_speed: cap on the linear speed [m/s] (ISO 10218-1 reduced speed).
        max_tcp_angular_speed: cap on the angular speed [rad/s].
        max_linear_acceleration: bound on the change of the linear velocity [m/s^2].
        max_angular_acceleration: bound on the change of the angular velocity [rad/s^2].
        rotation_inertia: i [kg·m²] of eq. (13), which eq. (16) neglects: the angular
            velocity follows eq. (19)'s with the time constant i / beta (0: eq. (19) as is).
    """

    translation: Deadband
    rotation: Deadband
    max_tcp_speed: float = 0.25  # [m/s]
    #: [m] the rotation dead-band grows by this times the hand force: a push whose line of
    #: action misses the grip point by up to this much is not a twist (0: the paper's fixed
    #: tau_r).
    grip_uncertainty: float = 0.0
    max_tcp_angular_speed: float = 1.0  # [rad/s]
    max_linear_acceleration: float = np.inf  # [m/s^2]
    max_angular_acceleration: float = np.inf  # [rad/s^2]
    rotation_inertia: float = 0.0  # [kg·m²]


@dataclass(frozen=True)
class HoldParams:
    """Stage 5, pose hold: feedback gains towards the reference pose (0: the paper's open loop).

    Attributes:
        gain_linear: position error to linear velocity [1/s].
        gain_angular: orientation error to angular velocity [1/s].
    """

    gain_linear: float = 0.0  # [1/s]
    gain_angular: float = 0.0  # [1/s]


@dataclass(frozen=True)
class IkParams:
    """Stage 6, eq. (21) and the limits around it (``hgcli.core.ik``).

    Attributes:
        q_min, q_max: joint range [rad], one entry per joint.
        qdot_max: joint speed limits [rad/s], one entry per joint.
        soft_margin: distance to a joint limit where the motion towards it starts slowing [rad].
        hard_margin: ... and where it stops [rad].
        sigma_threshold: below this smallest singular value of J, damping starts.
        max_damping: the damping at the singularity itself.
        sigma_slow: below this, motion into a singularity slows down.
        sigma_stop: ... and stops here.
        nullspace_gain: the redundancy task (keep the posture, stay off the limits) [1/s];
            0 turns it off.
    """

    q_min: Array
    q_max: Array
    qdot_max: Array
    soft_margin: float = np.deg2rad(10.0)  # [rad]
    hard_margin: float = np.deg2rad(2.0)  # [rad]
    sigma_threshold: float = 0.04
    max_damping: float = 0.04
    sigma_slow: float = 0.08
    sigma_stop: float = 0.03
    nullspace_gain: float = 0.0  # [1/s]


@dataclass(frozen=True)
class FeedforwardParams:
    """Stage 7, the elastic deflection feed-forward K^-1 J^T w from a low-passed wrench.

    Attributes:
        joint_stiffness: K [N·m/rad], one entry per joint.
        cutoff_hz: low-pass of the wrench while something moves [Hz].
        rest_cutoff_hz: the same while the admittance twist is zero [Hz].
        hand_force: f_0 of eq. (F1) [N]: while nothing moves, a hand force at or under it is
            no hand, and the deflection fed forward is the tool's modelled weight's alone
            (all of the low-passed wrench from 2 f_0 on); 0: the low-passed wrench always.
    """

    joint_stiffness: Array
    cutoff_hz: float = 2.0  # [Hz]
    rest_cutoff_hz: float = 0.2  # [Hz]
    hand_force: float = 0.0  # [N]


@dataclass(frozen=True)
class ServoLagParams:
    """Stage 7, the position servo's lag fed forward, eq. (S4).

    Attributes:
        coulomb: [rad] per joint, how far the motor stays behind a moving command by the
            gears' Coulomb friction (friction torque / servo stiffness).
        velocity: [s] per joint, how far it stays behind per unit speed (the servo's damping
            and the gears' viscous friction over its stiffness).
        smoothing: [rad/s] the joint speed over which the Coulomb term turns from one sign to
            the other (tanh(qdot / smoothing)): the hold loop's corrections at rest stay far
            below it, so the term does not flip with them.
    """

    coulomb: Array
    velocity: Array
    smoothing: float = 0.02  # [rad/s]


@dataclass(frozen=True)
class ControlParams:
    """Everything the control law needs besides its inputs, stage by stage.

    Attributes:
        dt: the control period [s].
        tool: stage 1, the tool's mass, centre of mass and sensor biases.
        admittance: stage 4.
        ik: stage 6.
        grip_in_sensor: stage 2, the point the hand moment is taken about (sensor frame) [m].
        groups: stage 3.
        hold: stage 5.
        feedforward: stage 7; ``None``: no deflection feed-forward.
        servo_lag: stage 7; ``None``: no servo-lag feed-forward.
        engine: what computes the tick, not what it computes: ``numpy`` (the functions of
            ``controller``, the specification) or ``compiled`` (the same law fused and
            compiled, ``hgcli.core.fused`` and ``hgcli.compiled``).
    """

    dt: float
    tool: ToolParameters
    admittance: AdmittanceParams
    ik: IkParams
    grip_in_sensor: Array = field(default_factory=lambda: np.zeros(3))
    groups: GroupParams = field(default_factory=GroupParams)
    hold: HoldParams = field(default_factory=HoldParams)
    feedforward: FeedforwardParams | None = None
    servo_lag: ServoLagParams | None = None
    engine: Literal["numpy", "compiled"] = "numpy"
