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
   command (feed-forward of the joint elasticity).
"""

from __future__ import annotations

from dataclasses import dataclass, field
from enum import StrEnum
from typing import NamedTuple

import numpy as np
from numpy.typing import NDArray

from hgcli.core import admittance, compensation, groups, ik
from hgcli.core.snapshot import KinematicsSnapshot
from hgcli.core.spatial import Twist, Wrench, exp_so3, log_so3, norm, shift_moment

Array = NDArray[np.float64]


class Mode(StrEnum):
    """How the hand wrench chooses the motion."""

    PRECISION = "precision"  # the paper: one base axis + (tilt or spin), eq. (4), (11)
    EXCLUSIVE = "exclusive"  # one of the three groups at a time, priority spin > tilt > translate
    FREE = "free"  # conventional 6-axis admittance, every axis moves with its component


@dataclass(frozen=True)
class Deadband:
    """Eq. (18)/(19) parameters: threshold f_r [N] or tau_r [N·m]; damping b or beta."""

    threshold: float
    damping: float


@dataclass(frozen=True)
class ControlParams:
    """Everything the control law needs besides its inputs. Units are SI throughout."""

    dt: float
    tool: compensation.ToolParameters
    translation: Deadband
    rotation: Deadband
    q_min: Array
    q_max: Array
    qdot_max: Array
    grip_in_sensor: Array = field(default_factory=lambda: np.zeros(3))
    mode: Mode = Mode.PRECISION
    hysteresis: float = 0.0
    hold_gain_linear: float = 0.0  # [1/s]
    hold_gain_angular: float = 0.0  # [1/s]
    max_tcp_speed: float = 0.25  # [m/s], ISO 10218-1 reduced speed
    max_tcp_angular_speed: float = 1.0  # [rad/s]
    max_linear_acceleration: float = np.inf  # [m/s^2]
    max_angular_acceleration: float = np.inf  # [rad/s^2]
    soft_margin: float = np.deg2rad(10.0)  # [rad]
    hard_margin: float = np.deg2rad(2.0)  # [rad]
    sigma_threshold: float = 0.04
    max_damping: float = 0.04
    sigma_slow: float = 0.08  # below this, motion into a singularity slows down
    sigma_stop: float = 0.03  # and stops here
    joint_stiffness: Array | None = None  # [N·m/rad]; None: no deflection feed-forward
    feedforward_cutoff_hz: float = 2.0  # low-pass of the wrench the feed-forward uses [Hz]
    feedforward_rest_cutoff_hz: float = 0.2  # the same while the admittance twist is zero [Hz]
    axis_mask: Array = field(default_factory=lambda: np.ones(6))  # 1 free, 0 locked
    axis_mask_in_tool: bool = False  # mask given in the TCP frame instead of the base frame
    R_base_user: Array | None = None  # mask given in this user frame (overrides the above)
    nullspace_gain: float = 0.0  # [1/s]: redundancy task, 0 = off
    switch_dwell: float = 0.0  # [s]: a rival axis/group must win this long before it takes over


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


def _unbiased(wrench_in_sensor: Wrench, params: ControlParams) -> Array:
    return np.concatenate(
        [
            wrench_in_sensor.force - params.tool.force_bias,
            wrench_in_sensor.torque - params.tool.torque_bias,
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
    if params is not None and params.joint_stiffness is not None and wrench_in_sensor is not None:
        ff = _unbiased(wrench_in_sensor, params)
        q_cmd = q_cmd + deflection(kin, ff, params.joint_stiffness)
    return ControlState(
        q_cmd=q_cmd,
        p_ref=kin.p_base_tcp.copy(),
        R_ref=kin.R_base_tcp.copy(),
        twist=np.zeros(6),
        ff_wrench=ff,
        q_rest=q_cmd.copy(),
    )


def _mask_matrix(params: ControlParams, R_base_tcp: Array) -> tuple[Array, Array]:
    lin, ang = np.diag(params.axis_mask[:3]), np.diag(params.axis_mask[3:])
    if params.R_base_user is not None:
        R = params.R_base_user
        return R @ lin @ R.T, R @ ang @ R.T
    if params.axis_mask_in_tool:
        return R_base_tcp @ lin @ R_base_tcp.T, R_base_tcp @ ang @ R_base_tcp.T
    return lin, ang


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
    params: ControlParams,
    previous: ControlState,
) -> tuple[groups.TranslationCommand, groups.RotationCommand, tuple[int, int], tuple[int, int]]:
    """Stage 3: the force and moment commands of the chosen mode (base frame).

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
    dwell = int(round(params.switch_dwell / params.dt))
    trans = groups.select_translation(force_base, previous.axis, params.hysteresis)
    axis, pending = _latch(trans.axis, previous.axis, groups.NO_AXIS, previous.pending, dwell)
    if axis != trans.axis:
        kept = np.zeros(3)
        kept[axis] = force_base[axis]
        trans = groups.TranslationCommand(kept, axis)
    m_xy, m_z = groups.split_moment(moment_sensor, R_base_sensor)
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
        if rot.group != groups.Rotation.NONE and norm(rot.moment) > params.rotation.threshold:
            trans = groups.TranslationCommand(np.zeros(3), groups.NO_AXIS)
        else:
            rot = groups.RotationCommand(np.zeros(3), groups.Rotation.NONE)
    return trans, rot, pending, pending_rot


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
    moment_sensor = at_grip.torque
    if params.R_base_user is not None or not params.axis_mask.all():
        lin_mask, ang_mask = _mask_matrix(params, kin.R_base_tcp)
        force_base = lin_mask @ force_base
        moment_sensor = kin.R_base_sensor.T @ (ang_mask @ (kin.R_base_sensor @ moment_sensor))

    # 3: motion groups.
    trans, rot, pending, pending_rot = select_motion(
        force_base, moment_sensor, kin.R_base_sensor, params, state
    )

    # 4: dead-band admittance, eq. (18)-(20), then speed cap and bounded acceleration.
    v = admittance.deadband_velocity(
        trans.force, params.translation.threshold, params.translation.damping
    )
    w = admittance.deadband_velocity(rot.moment, params.rotation.threshold, params.rotation.damping)
    v = ik.clamp_norm(v, params.max_tcp_speed)
    w = ik.clamp_norm(w, params.max_tcp_angular_speed)
    v = ik.rate_limit(v, state.twist[:3], params.max_linear_acceleration * dt)
    w = ik.rate_limit(w, state.twist[3:], params.max_angular_acceleration * dt)

    # 5: pose hold towards the reference, which the admittance twist moves.
    p_err = state.p_ref - fb.p_base_tcp
    r_err = log_so3(state.R_ref @ fb.R_base_tcp.T)
    twist = np.concatenate(
        [v + params.hold_gain_linear * p_err, w + params.hold_gain_angular * r_err]
    )

    # 6: eq. (21), limits, integration.
    sol = ik.damped_pseudo_inverse(kc.J_base_tcp, twist, params.sigma_threshold, params.max_damping)
    qdot_task = sol.qdot
    if params.nullspace_gain > 0.0 and state.q_rest is not None:
        qdot_task = qdot_task + ik.nullspace_velocity(
            sol.nullspace,
            state.q_cmd,
            state.q_rest,
            params.nullspace_gain,
            params.q_min,
            params.q_max,
            params.soft_margin,
        )
    scale = min(
        ik.speed_scale(qdot_task, params.qdot_max),
        ik.limit_margin_scale(
            state.q_cmd,
            qdot_task,
            params.q_min,
            params.q_max,
            params.soft_margin,
            params.hard_margin,
        ),
        ik.singularity_scale(sol.sigma_min, state.sigma, params.sigma_slow, params.sigma_stop),
    )
    qdot = qdot_task * scale
    q_cmd = state.q_cmd + qdot * dt
    # The reference moves only as far as the robot was allowed to move.
    p_ref = state.p_ref + v * scale * dt
    R_ref = exp_so3(w * scale * dt) @ state.R_ref

    # 7: elastic deflection feed-forward, from a low-passed wrench (the tool's inertial
    # reaction is fast; cancelling it with the loop's delay would destabilise the servo).
    # At rest the filter is slower still, so sensor noise does not jitter a held pose.
    q_command = q_cmd
    ff = state.ff_wrench
    translating, rotating = bool(v.any()), bool(w.any())
    moving = translating or rotating
    if params.joint_stiffness is not None:
        w_now = _unbiased(wrench_in_sensor, params)
        cutoff = params.feedforward_cutoff_hz if moving else params.feedforward_rest_cutoff_hz
        alpha = 1.0 - np.exp(-2.0 * np.pi * cutoff * dt)
        ff = w_now if ff is None else ff + alpha * (w_now - ff)
        q_command = q_cmd - deflection(kin, ff, params.joint_stiffness)

    axis = trans.axis if translating else groups.NO_AXIS
    rotation = rot.group if rotating else groups.Rotation.NONE
    new_state = ControlState(
        q_cmd=q_cmd,
        p_ref=p_ref,
        R_ref=R_ref,
        twist=np.concatenate([v * scale, w * scale]),
        axis=axis,
        rotation=rotation,
        ff_wrench=ff,
        q_rest=state.q_rest,
        pending=pending,
        pending_rotation=pending_rot,
        sigma=sol.sigma_min,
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
        sigma_min=sol.sigma_min,
        damping=sol.damping,
        speed_scale=scale,
    )

