"""One tick of precise hand-guiding: wrench in, joint position command out.

The stages, each a pure function of its own module:

1. gravity compensation, eq. (1)-(3), (5)-(6) (``compensation``);
2. the hand moment taken about the grip point, so a push on the handle is not read as a moment;
3. the motion groups, eq. (4), (7)-(11) (``groups``), or a plain 6-axis admittance (FREE mode);
4. the dead-band admittance law, eq. (18)-(19) (``admittance``), then the TCP speed cap and a
   bounded acceleration;
5. pose hold: the commanded twist moves a reference pose; every direction is pulled back to that
   reference by feedback from the measured TCP, so axes that are not guided stay locked and the
   joint elasticity and integration error do not accumulate (gain 0 gives the paper's open loop);
6. eq. (21) with singularity-adaptive damping, joint speed limits and joint-range margins
   (``ik``), integrated to the joint position command;
7. optionally, the elastic deflection that the measured wrench causes, K^-1 J^T w, added to the
   command (feed-forward of the joint elasticity), and the position servo's lag behind a moving
   command, eq. (S4) (:func:`servo_lag`).

The TCP speed caps bound the twist after the hold correction too, and the step of the command
that is sent, feed-forward included, is scaled into the joint speed limits and the TCP caps
(:func:`cap_twist`, :func:`command_scale`): no parameter makes the robot move faster.

Stages 3-7 are the functions :func:`lock_axes` and :func:`select_motion`,
:func:`admittance_twist`, :func:`hold_twist`, :func:`joint_motion`, :func:`feedforward` and
:func:`servo_lag`; each reads only its own part of :class:`ControlParams` (``groups``,
``admittance``, ``hold``, ``ik``, ``feedforward``, ``servo_lag``; see
:mod:`hgcli.core.control_params`). :func:`step` chains them.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import NamedTuple

import numpy as np
from numpy.typing import NDArray

from hgcli.core import admittance, compensation, groups, ik
from hgcli.core.control_params import (
    AdmittanceParams,
    AxisLock,
    ControlParams,
    Deadband,
    FeedforwardParams,
    GroupParams,
    HoldParams,
    IkParams,
    Mode,
    ServoLagParams,
)
from hgcli.core.snapshot import KinematicsSnapshot
from hgcli.core.spatial import Twist, Wrench, exp_so3, log_so3, norm, shift_moment

__all__ = [
    "AdmittanceParams",
    "AxisLock",
    "ControlParams",
    "ControlState",
    "Deadband",
    "FeedforwardParams",
    "GroupParams",
    "HoldParams",
    "IkParams",
    "JointMotion",
    "Mode",
    "ServoLagParams",
    "StepResult",
    "admittance_twist",
    "cap_twist",
    "command_scale",
    "deflection",
    "fed_forward",
    "feedforward",
    "hand_share",
    "hold_twist",
    "initial_state",
    "joint_motion",
    "lock_axes",
    "select_motion",
    "servo_lag",
    "step",
]

Array = NDArray[np.float64]


@dataclass(frozen=True)
class ControlState:
    """What the control law carries from one tick to the next.

    Attributes:
        q_cmd: the integrated joint command without deflection feed-forward [rad].
        p_ref, R_ref: the reference TCP pose the hold feedback pulls towards (base frame).
        twist: the admittance twist of the previous tick, after limits [m/s, rad/s].
        axis: the translation axis selected at the previous tick (-1 none).
        rotation: the rotation group selected at the previous tick.
    """

    q_cmd: Array
    p_ref: Array
    R_ref: Array
    twist: Array
    axis: int = groups.NO_AXIS
    rotation: groups.Rotation = groups.Rotation.NONE
    ff_wrench: Array | None = None  # low-passed wrench (sensor frame, bias removed)
    q_rest: Array | None = None  # the posture the null-space task keeps (start posture)
    pending: tuple[int, int] = (groups.NO_AXIS, 0)  # rival translation axis, ticks it has won
    pending_rotation: tuple[int, int] = (0, 0)  # rival rotation group, ticks it has won
    sigma: float = float("inf")  # smallest singular value of J at the previous tick
    q_sent: Array | None = None  # the command sent at the previous tick, incl. feed-forward


class StepResult(NamedTuple):
    """Everything one tick computed; the loop records it."""

    state: ControlState
    q_command: Array  # what is sent to the robot [rad]
    hand_in_sensor: Wrench  # compensated wrench, moment about the sensor origin
    force_cmd_base: Array  # eq. (4) [N]
    moment_cmd_base: Array  # eq. (11) [N·m], about the grip point
    twist: Twist  # the commanded twist incl. hold correction [m/s, rad/s]
    axis: int  # the translation axis that moves this tick (-1: none, below the dead-band)
    rotation: groups.Rotation  # the rotation group that moves this tick
    sigma_min: float
    damping: float
    speed_scale: float


def deflection(kin: KinematicsSnapshot, wrench_in_sensor: Array, stiffness: Array) -> Array:
    """Joint deflection [rad] a wrench on the sensor causes on joints of stiffness K [N·m/rad].

    The servo settles where K (q_c - q) + J^T w = 0, so q - q_c = K^-1 J^T w, with w the wrench
    the tool exerts on the flange (at the sensor origin, moved here to the TCP).
    """
    R = kin.R_base_sensor
    at_sensor = Wrench(R @ wrench_in_sensor[:3], R @ wrench_in_sensor[3:])
    at_tcp = shift_moment(at_sensor, kin.p_base_tcp - kin.p_base_sensor)
    return (kin.J_base_tcp.T @ at_tcp.as_array()) / stiffness


def _unbiased(wrench_in_sensor: Wrench, tool: compensation.ToolParameters) -> Array:
    """The raw reading without the sensor bias, [f; tau] in the sensor frame [N, N·m]."""
    return np.concatenate(
        [
            wrench_in_sensor.force - tool.force_bias,
            wrench_in_sensor.torque - tool.torque_bias,
        ]
    )


def initial_state(
    kin: KinematicsSnapshot,
    q_commanded: Array | None = None,
    params: ControlParams | None = None,
    wrench_in_sensor: Wrench | None = None,
) -> ControlState:
    """Start holding the pose the robot is measured at, without a jump of the command.

    Args:
        kin: kinematics at the measured joint positions.
        q_commanded: the command the robot is executing now (default: the measured q).
        params, wrench_in_sensor: when the deflection feed-forward is on, the first command
            must still equal ``q_commanded``: the integrated command starts offset by it.
    """
    q_cmd = (kin.q if q_commanded is None else np.asarray(q_commanded, dtype=float)).copy()
    ff = None
    if params is not None and params.feedforward is not None and wrench_in_sensor is not None:
        ff = _unbiased(wrench_in_sensor, params.tool)
        hand = compensation.hand_wrench_in_sensor(wrench_in_sensor, kin.R_base_sensor, params.tool)
        used = fed_forward(ff, ff, hand.as_array(), False, params.feedforward)
        q_cmd = q_cmd + deflection(kin, used, params.feedforward.joint_stiffness)
    q_sent = (kin.q if q_commanded is None else np.asarray(q_commanded, dtype=float)).copy()
    return ControlState(
        q_cmd=q_cmd,
        p_ref=kin.p_base_tcp.copy(),
        R_ref=kin.R_base_tcp.copy(),
        twist=np.zeros(6),
        ff_wrench=ff,
        q_rest=q_cmd.copy(),
        q_sent=q_sent,
    )


def lock_axes(
    force_base: Array,
    moment_sensor: Array,
    R_base_sensor: Array,
    R_base_tcp: Array,
    lock: AxisLock,
) -> tuple[Array, Array]:
    """Stage 3, first: keep only the components of the hand wrench along the free axes.

    The mask M = diag(mask) is rotated into the frame it is given in (R M R^T, with R the user
    frame or the TCP orientation) and applied to the force (base frame) and to the moment
    (sensor frame, through the base frame). With every axis free it returns its inputs.
    """
    if lock.R_base_user is None and lock.mask.all():
        return force_base, moment_sensor
    lin, ang = np.diag(lock.mask[:3]), np.diag(lock.mask[3:])
    if lock.R_base_user is not None:
        R = lock.R_base_user
        lin, ang = R @ lin @ R.T, R @ ang @ R.T
    elif lock.in_tool:
        lin, ang = R_base_tcp @ lin @ R_base_tcp.T, R_base_tcp @ ang @ R_base_tcp.T
    return lin @ force_base, R_base_sensor.T @ (ang @ (R_base_sensor @ moment_sensor))


def _latch(
    candidate: int, current: int, none: int, pending: tuple[int, int], dwell_ticks: int
) -> tuple[int, tuple[int, int]]:
    """Switch from ``current`` to ``candidate`` only after it has won ``dwell_ticks`` in a row."""
    if candidate == current or current == none or candidate == none or dwell_ticks <= 1:
        return candidate, (none, 0)
    rival, count = pending
    count = count + 1 if rival == candidate else 1
    if count >= dwell_ticks:
        return candidate, (none, 0)
    return current, (candidate, count)


def select_motion(
    force_base: Array,
    moment_sensor: Array,
    R_base_sensor: Array,
    params: GroupParams,
    previous: ControlState,
    dt: float,
    rotation_threshold: float,
    R_base_tcp: Array | None = None,
) -> tuple[groups.TranslationCommand, groups.RotationCommand, tuple[int, int], tuple[int, int]]:
    """Stage 3: the force and moment commands of the chosen mode (base frame).

    Args:
        force_base, moment_sensor: the hand wrench about the grip point, after the axis lock.
        params: mode, hysteresis and switch dwell.
        previous: the state of the previous tick (its choice and the latching counters).
        dt: the control period [s], the unit the switch dwell is counted in.
        rotation_threshold: tau_r [N·m] of eq. (19): in EXCLUSIVE mode a rotation above it
            takes priority over the translation.
        R_base_tcp: the TCP frame, whose z axis is the tool axis that eq. (7)-(10) split the
            moment about (default: the sensor frame, as for a straight tool).

    Returns also the latching state (rival and count) of the translation and rotation choice.
    """
    if params.mode is Mode.FREE:
        moment_base = R_base_sensor @ moment_sensor
        return (
            groups.TranslationCommand(force_base, groups.NO_AXIS),
            groups.RotationCommand(moment_base, groups.Rotation.NONE),
            (groups.NO_AXIS, 0),
            (0, 0),
        )
    dwell = int(round(params.switch_dwell / dt))
    trans = groups.select_translation(force_base, previous.axis, params.hysteresis)
    axis, pending = _latch(trans.axis, previous.axis, groups.NO_AXIS, previous.pending, dwell)
    if axis != trans.axis:
        kept = np.zeros(3)
        kept[axis] = force_base[axis]
        trans = groups.TranslationCommand(kept, axis)
    # Eq. (7)-(10) about the tool's axis: the TCP frame's z, not the sensor's (a bent tool's
    # spin must stay a spin).
    R_base_tcp = R_base_sensor if R_base_tcp is None else R_base_tcp
    moment_tcp = R_base_tcp.T @ (R_base_sensor @ moment_sensor)
    m_xy, m_z = groups.split_moment(moment_tcp, R_base_tcp)
    rot = groups.select_rotation(m_xy, m_z, previous.rotation, params.hysteresis)
    group, pending_rot = _latch(
        int(rot.group), int(previous.rotation), 0, previous.pending_rotation, dwell
    )
    if group != int(rot.group):
        rot = groups.RotationCommand(
            m_xy if group == groups.Rotation.TILT else m_z, groups.Rotation(group)
        )
    if params.mode is Mode.EXCLUSIVE:
        # Priority spin > tilt > translation, each only if above its threshold.
        if rot.group != groups.Rotation.NONE and norm(rot.moment) > rotation_threshold:
            trans = groups.TranslationCommand(np.zeros(3), groups.NO_AXIS)
        else:
            rot = groups.RotationCommand(np.zeros(3), groups.Rotation.NONE)
    return trans, rot, pending, pending_rot


#: A rotation group stays chosen while its moment is above this fraction of the dead-band.
LATCH_FRACTION = 0.5


def rotation_threshold(params: AdmittanceParams, hand_force: float) -> float:
    """The rotation dead-band tau_r of eq. (19), grown by the moment a push of ``hand_force``
    [N] makes when it misses the grip point by up to ``grip_uncertainty`` [m] [N·m].

    A hand's centre of pressure is uncertain by centimetres: a 15 N push 3 cm off the grip
    point is a 0.45 N·m moment, above the paper's 0.4 N·m dead-band. Without a push the
    dead-band is the paper's, so a deliberate twist starts as before.
    """
    return params.rotation.threshold + params.grip_uncertainty * hand_force


def admittance_twist(
    force: Array,
    moment: Array,
    previous_twist: Array,
    params: AdmittanceParams,
    dt: float,
    rotation_threshold: float | None = None,
) -> tuple[Array, Array]:
    """Stage 4: eq. (18)-(19), then the speed caps, the rotation's inertia (eq. (13)) and the
    bounded acceleration.

    Args:
        force, moment: the commands of the motion groups (base frame) [N, N·m].
        previous_twist: the admittance twist of the previous tick, after limits [m/s, rad/s].
        params: the dead-bands and the limits.
        dt: the control period [s].
        rotation_threshold: tau_r [N·m] to use (:func:`rotation_threshold`); default the
            configured one.

    Returns:
        The linear [m/s] and angular [rad/s] velocity, base frame.
    """
    tau_r = params.rotation.threshold if rotation_threshold is None else rotation_threshold
    v = admittance.deadband_velocity(
        force, params.translation.threshold, params.translation.damping
    )
    w = admittance.deadband_velocity(moment, tau_r, params.rotation.damping)
    v = ik.clamp_norm(v, params.max_tcp_speed)
    w = ik.clamp_norm(w, params.max_tcp_angular_speed)
    w = admittance.inertial_velocity(
        w, previous_twist[3:], params.rotation_inertia, params.rotation.damping, dt
    )
    v = ik.rate_limit(v, previous_twist[:3], params.max_linear_acceleration * dt)
    w = ik.rate_limit(w, previous_twist[3:], params.max_angular_acceleration * dt)
    return v, w


def hold_twist(
    v: Array,
    w: Array,
    p_ref: Array,
    R_ref: Array,
    feedback: KinematicsSnapshot,
    params: HoldParams,
) -> Array:
    """Stage 5: the admittance twist plus the feedback towards the reference pose.

    x_dot = [v + k_p (p_ref - p); w + k_r log(R_ref R^T)], with p, R the feedback TCP pose
    (base frame) [m/s, rad/s].
    """
    p_err = p_ref - feedback.p_base_tcp
    r_err = log_so3(R_ref @ feedback.R_base_tcp.T)
    return np.concatenate([v + params.gain_linear * p_err, w + params.gain_angular * r_err])


def cap_twist(twist: Array, params: AdmittanceParams) -> Array:
    """The TCP speed caps on the twist that is sent, hold correction included [m/s, rad/s].

    The caps of stage 4 bound the admittance twist; a large hold error (a pose far from its
    reference) would add to it without bound, so the sum is capped again.
    """
    return np.concatenate(
        [
            ik.clamp_norm(twist[:3], params.max_tcp_speed),
            ik.clamp_norm(twist[3:], params.max_tcp_angular_speed),
        ]
    )


def command_scale(
    dq: Array, J_base_tcp: Array, dt: float, admittance: AdmittanceParams, limits: IkParams
) -> float:
    """The factor in (0, 1] that keeps the step ``dq`` [rad] of the command sent within the
    joint speed limits and the TCP speed caps (first order, J dq / dt) over one period ``dt``.

    The last guard of the tick: whatever the stages before it added (the deflection
    feed-forward grows as K^-1 J^T w for a small stiffness estimate K), the robot is never
    commanded faster than these limits.
    """
    qdot = dq / dt
    scale = ik.speed_scale(qdot, limits.qdot_max)
    tcp = J_base_tcp @ qdot
    for speed, cap in (
        (float(np.linalg.norm(tcp[:3])), admittance.max_tcp_speed),
        (float(np.linalg.norm(tcp[3:])), admittance.max_tcp_angular_speed),
    ):
        if speed > cap:
            scale = min(scale, cap / speed)
    return scale


class JointMotion(NamedTuple):
    """Result of :func:`joint_motion`.

    Attributes:
        qdot: the joint velocity after every limit [rad/s].
        scale: the uniform factor the limits applied to the eq. (21) velocity (1: none).
        sigma_min: the smallest singular value of J.
        damping: the damping lambda of the pseudo-inverse.
    """

    qdot: Array
    scale: float
    sigma_min: float
    damping: float


def joint_motion(
    J_base_tcp: Array, twist: Array, previous: ControlState, params: IkParams
) -> JointMotion:
    """Stage 6: eq. (21) with singularity-adaptive damping, the null-space task, then the
    joint speed limits, the joint-range margins and the singularity margin (uniform scaling).

    Args:
        J_base_tcp: the 6 x n Jacobian at the commanded joints.
        twist: the commanded twist [m/s, rad/s], base frame.
        previous: the previous state (its command, rest posture and sigma_min).
        params: joint limits, margins and damping.
    """
    sol = ik.damped_pseudo_inverse(J_base_tcp, twist, params.sigma_threshold, params.max_damping)
    qdot_task = sol.qdot
    if params.nullspace_gain > 0.0 and previous.q_rest is not None:
        qdot_task = qdot_task + ik.nullspace_velocity(
            sol.nullspace,
            previous.q_cmd,
            previous.q_rest,
            params.nullspace_gain,
            params.q_min,
            params.q_max,
            params.soft_margin,
        )
    scale = min(
        ik.speed_scale(qdot_task, params.qdot_max),
        ik.limit_margin_scale(
            previous.q_cmd,
            qdot_task,
            params.q_min,
            params.q_max,
            params.soft_margin,
            params.hard_margin,
        ),
        ik.singularity_scale(sol.sigma_min, previous.sigma, params.sigma_slow, params.sigma_stop),
    )
    return JointMotion(qdot_task * scale, scale, sol.sigma_min, sol.damping)


def hand_share(hand_force: float, threshold: float) -> float:
    """Eq. (F1): how much of the hand's wrench the feed-forward takes while nothing moves.

    s = clip(|f_h| / f_0 - 1, 0, 1): none at or under f_0 (``threshold``), all of it from
    2 f_0 on, a ramp between so that the share never steps with the force. A hand force that
    small is the sensor's noise and drift or a calibration's residual, not a hand; and a hand
    that lets go takes its deflection with it: the arm springs back while its last newtons
    fade in about 25 ms, far faster than a low-pass of the measured wrench follows
    (docs/control.md, "The release"). ``threshold`` 0: s = 1 always.
    """
    if threshold <= 0.0:
        return 1.0
    return min(1.0, max(0.0, hand_force / threshold - 1.0))


def fed_forward(
    filtered: Array, wrench_unbiased: Array, hand: Array, moving: bool, params: FeedforwardParams
) -> Array:
    """The wrench whose deflection stage 7 feeds forward: the low-passed one while something
    moves; at rest, the tool's modelled weight w_g = w - w_h (this tick's reading without the
    hand) and the share s of eq. (F1) of what the low-pass holds beyond it,
    w_g + s (w_f - w_g), with s from this tick's hand force: a hand that lets go takes its
    share with it at once, while the low-pass itself stays as slow as the loop's stability
    asks. At once is also its fault: a stiff servo follows the step and jolts, so it is off
    as shipped (``hand_force`` 0; docs/control.md, "The release")."""
    if moving:
        return filtered
    s = hand_share(norm(hand[:3]), params.hand_force)
    if s >= 1.0:
        return filtered
    weight = wrench_unbiased - hand
    return weight + s * (filtered - weight)


def feedforward(
    filtered: Array | None,
    wrench_unbiased: Array,
    hand: Array,
    kin: KinematicsSnapshot,
    moving: bool,
    params: FeedforwardParams,
    dt: float,
) -> tuple[Array, Array]:
    """Stage 7: low-pass the wrench, and the joint deflection it causes, K^-1 J^T w.

    A first-order filter, w_f += (1 - exp(-2 pi f_c dt)) (w - w_f), with f_c the guided cutoff
    while something moves and the rest cutoff otherwise. Both are slow: the tool's inertial
    reaction is in the reading, and cancelling it through the loop's delay and the hand's
    compliance would ring the arm. The deflection fed forward is that of :func:`fed_forward`
    (at rest, eq. (F1)).

    Args:
        filtered: the filtered wrench of the previous tick (``None``: start from this one).
        wrench_unbiased: this tick's reading without bias, [f; tau] in the sensor frame.
        hand: this tick's hand wrench (the reading compensated, eq. (1)-(6)), [f; tau] in
            the sensor frame, the moment about its origin.
        kin: kinematics at the measured joints.
        moving: whether the admittance twist is non-zero.
        params: stiffness, cutoffs and the hand force of eq. (F1).
        dt: the control period [s].

    Returns:
        The filtered wrench and the deflection [rad] to subtract from the command.
    """
    cutoff = params.cutoff_hz if moving else params.rest_cutoff_hz
    alpha = 1.0 - np.exp(-2.0 * np.pi * cutoff * dt)
    ff = wrench_unbiased if filtered is None else filtered + alpha * (wrench_unbiased - filtered)
    used = fed_forward(ff, wrench_unbiased, hand, moving, params)
    return ff, deflection(kin, used, params.joint_stiffness)


def servo_lag(qdot: Array, params: ServoLagParams) -> Array:
    """Stage 7, eq. (S4): how far [rad] each joint's position servo stays behind a command
    moving at ``qdot`` [rad/s], added to the command so that the motor is where it is meant to
    be: dq = c tanh(qdot / v_s) + d qdot.

    A P(D) servo holds its error e where its torque K_servo e meets the load. Moving, the load
    grows by the gears' Coulomb friction F_c sign(qdot) and by the viscous terms (the servo's
    own damping on the motor speed, the gears' viscous friction) b qdot: e = c sign(qdot) +
    d qdot with c = F_c / K_servo and d = b / K_servo. The torque sensor sits on the link side
    of the gears and never sees the friction, so neither the link-side estimate nor the
    deflection feed-forward corrects it; the hold loop does, at its own bandwidth, after the
    tool has turned (a wrist servo of 535 N·m/rad and 1 N·m of friction: 0.1 deg). The sign is
    smoothed over ``params.smoothing``, so that a joint that reverses, or stands still under
    the hold loop's small corrections, is not kicked by the full step.
    """
    return params.coulomb * np.tanh(qdot / params.smoothing) + params.velocity * qdot


def step(
    state: ControlState,
    wrench_in_sensor: Wrench,
    kin: KinematicsSnapshot,
    params: ControlParams,
    kin_feedback: KinematicsSnapshot | None = None,
    kin_command: KinematicsSnapshot | None = None,
) -> StepResult:
    """One control tick.

    Args:
        state: the state returned by the previous tick (or :func:`initial_state`).
        wrench_in_sensor: the raw F/T reading in the sensor frame [N, N·m].
        kin: kinematics at the measured joint positions (compensation and Jacobian).
        params: the control parameters.
        kin_feedback: kinematics of the pose the hold feedback compares with the reference;
            defaults to ``kin`` (the measured TCP).
        kin_command: kinematics at ``state.q_cmd``, whose Jacobian integrates the command
            (the paper's iterative solution, Fig. 4); defaults to ``kin``.
    """
    dt = params.dt
    fb = kin if kin_feedback is None else kin_feedback
    kc = kin if kin_command is None else kin_command

    # 1-2: hand wrench, moment about the grip point.
    hand = compensation.hand_wrench_in_sensor(wrench_in_sensor, kin.R_base_sensor, params.tool)
    at_grip = shift_moment(hand, params.grip_in_sensor)
    force_base = compensation.to_base(kin.R_base_sensor, at_grip.force)

    # 3: axis lock, motion groups.
    force_base, moment_sensor = lock_axes(
        force_base, at_grip.torque, kin.R_base_sensor, kin.R_base_tcp, params.groups.axis_lock
    )
    tau_r = rotation_threshold(params.admittance, norm(at_grip.force))
    trans, rot, pending, pending_rot = select_motion(
        force_base,
        moment_sensor,
        kin.R_base_sensor,
        params.groups,
        state,
        dt,
        tau_r,
        kin.R_base_tcp,
    )

    # 4: dead-band admittance, speed cap and bounded acceleration.
    v, w = admittance_twist(trans.force, rot.moment, state.twist, params.admittance, dt, tau_r)

    # 5: pose hold towards the reference, which the admittance twist moves.
    twist = hold_twist(v, w, state.p_ref, state.R_ref, fb, params.hold)
    twist = cap_twist(twist, params.admittance)  # the caps hold for the sum

    # 6: eq. (21), limits, integration.
    motion = joint_motion(kc.J_base_tcp, twist, state, params.ik)
    scale = motion.scale
    q_cmd = state.q_cmd + motion.qdot * dt
    # The reference moves only as far as the robot was allowed to move.
    p_ref = state.p_ref + v * scale * dt
    R_ref = exp_so3(w * scale * dt) @ state.R_ref

    # 7: elastic deflection and servo lag feed-forward.
    q_command = q_cmd
    ff = state.ff_wrench
    translating, rotating = bool(v.any()), bool(w.any())
    if params.feedforward is not None:
        w_now = _unbiased(wrench_in_sensor, params.tool)
        ff, deflected = feedforward(
            ff, w_now, hand.as_array(), kin, translating or rotating, params.feedforward, dt
        )
        q_command = q_cmd - deflected
    if params.servo_lag is not None:
        q_command = q_command + servo_lag(motion.qdot, params.servo_lag)
    if state.q_sent is not None:  # the command sent moves within the joint and TCP limits
        dq = q_command - state.q_sent
        q_command = state.q_sent + dq * command_scale(
            dq, kc.J_base_tcp, dt, params.admittance, params.ik
        )

    axis = trans.axis if translating else groups.NO_AXIS
    rotation = rot.group if rotating else groups.Rotation.NONE
    # The state keeps the chosen rotation group while its moment stays above a half of the
    # dead-band, moving or not: a one-tick dip of a tapering spin under tau_r does not hand the
    # choice to a rival without the hysteresis and the dwell (the hand's own tilt moment took
    # a bent tool's spin over that way; docs/control.md).
    latched = rot.group if rotating or norm(rot.moment) >= LATCH_FRACTION * tau_r else rotation
    new_state = ControlState(
        q_cmd=q_cmd,
        p_ref=p_ref,
        R_ref=R_ref,
        twist=np.concatenate([v * scale, w * scale]),
        axis=axis,
        rotation=latched,
        ff_wrench=ff,
        q_rest=state.q_rest,
        pending=pending,
        pending_rotation=pending_rot,
        sigma=motion.sigma_min,
        q_sent=q_command,
    )
    return StepResult(
        state=new_state,
        q_command=q_command,
        hand_in_sensor=hand,
        force_cmd_base=trans.force,
        moment_cmd_base=rot.moment,
        twist=Twist(twist[:3] * scale, twist[3:] * scale),
        axis=axis,
        rotation=rotation,
        sigma_min=motion.sigma_min,
        damping=motion.damping,
        speed_scale=scale,
    )
