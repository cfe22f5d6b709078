"""Assembling a run from options: tool, control parameters, plugins, kinematics."""

from __future__ import annotations

import logging
from collections.abc import Callable
from dataclasses import dataclass
from pathlib import Path
from typing import Any, Literal

import numpy as np

from hgcli import registry
from hgcli.config import GuideConfig, ToolConfig, merge_tables, read_toml, validate
from hgcli.config import load_tool as config_load_tool
from hgcli.core import compensation, controller, elasticity
from hgcli.core.spatial import rpy_to_matrix
from hgcli.errors import ConfigError
from hgcli.kinematics import Kinematics
from hgcli.plugin_api import PluginContext, RobotDriver, RobotState, WrenchSource
from hgcli.robot_model import JointLimits

log = logging.getLogger(__name__)


load_tool = config_load_tool


def load_guide_config(path: Path | None, overrides: dict[str, Any] | None = None) -> GuideConfig:
    """The guide config file with ``overrides`` merged over it, table by table (a None value
    leaves the file's)."""
    data = merge_tables(read_toml(path) if path is not None else {}, overrides or {})
    return validate(GuideConfig, data, str(path) if path else "guide options")


def tool_parameters(tool: ToolConfig) -> compensation.ToolParameters:
    return tool.parameters()


def control_params(
    cfg: GuideConfig, tool: ToolConfig, limits: JointLimits
) -> controller.ControlParams:
    """The pure control law's parameters from the validated configs.

    The joint arrays take their length from ``limits`` (one entry per joint of the robot).
    With ``engine = "compiled"`` this also loads the compiled step (:func:`prepare_engine`).
    """
    lim = cfg.limits
    axes = cfg.axes
    params = controller.ControlParams(
        dt=1.0 / cfg.rate_hz,
        tool=tool_parameters(tool),
        grip_in_sensor=tool.grip_in_sensor(),
        groups=controller.GroupParams(
            mode=controller.Mode(cfg.mode),
            hysteresis=cfg.hysteresis,
            switch_dwell=cfg.switch_dwell_s,
            axis_lock=controller.AxisLock(
                mask=axes.mask(),
                in_tool=axes.frame == "tool",
                R_base_user=(
                    rpy_to_matrix(np.deg2rad(axes.user_rpy_deg)) if axes.frame == "user" else None
                ),
            ),
        ),
        admittance=controller.AdmittanceParams(
            translation=controller.Deadband(cfg.translation.threshold, cfg.translation.damping),
            rotation=controller.Deadband(cfg.rotation.threshold, cfg.rotation.damping),
            grip_uncertainty=cfg.rotation.grip_uncertainty,
            max_tcp_speed=lim.max_tcp_speed,
            max_tcp_angular_speed=lim.max_tcp_angular_speed,
            max_linear_acceleration=lim.max_linear_acceleration,
            max_angular_acceleration=lim.max_angular_acceleration,
            rotation_inertia=cfg.rotation.inertia,
        ),
        hold=controller.HoldParams(
            gain_linear=cfg.hold.gain_linear, gain_angular=cfg.hold.gain_angular
        ),
        ik=controller.IkParams(
            q_min=limits.q_min,
            q_max=limits.q_max,
            qdot_max=limits.qdot_max,
            soft_margin=np.deg2rad(lim.soft_margin_deg),
            hard_margin=np.deg2rad(lim.hard_margin_deg),
            sigma_threshold=lim.sigma_threshold,
            max_damping=lim.max_damping,
            sigma_slow=lim.sigma_slow,
            sigma_stop=lim.sigma_stop,
            nullspace_gain=cfg.redundancy.gain,
        ),
        feedforward=(
            controller.FeedforwardParams(
                joint_stiffness=feedforward_stiffness(cfg, limits),
                cutoff_hz=cfg.hold.feedforward_cutoff_hz,
                rest_cutoff_hz=cfg.hold.feedforward_rest_cutoff_hz,
                hand_force=cfg.hold.feedforward_hand_force,
            )
            if cfg.hold.deflection_feedforward
            else None
        ),
        servo_lag=servo_lag(cfg, limits),
        engine=cfg.engine,
    )
    if params.engine == "compiled":
        prepare_engine()
    return params


def prepare_engine() -> None:
    """Load the compiled step (``hgcli.compiled``) now, before any robot is opened.

    The kernels are compiled at the first run on a machine (a minute on a loaded 2-core
    machine) and loaded from the disk cache after (numba's import and set-up, about a second
    there); the control law is then made without waiting, and its first tick is not late.
    Not on a thread of its own: the rest of start-up is Python too, and a thread that holds
    the interpreter makes every file read of the main thread's imports wait for it (measured:
    +5 s against +3.6 s loaded in line, at load 11).
    """
    from hgcli import compiled

    compiled.kernels()


def joint_stiffness(cfg: GuideConfig, limits: JointLimits) -> np.ndarray:
    """The controller's estimate of the joints' stiffness [N·m/rad], one per joint.

    Raises:
        ConfigError: a list of the wrong length.
    """
    return _per_joint(cfg.hold.joint_stiffness, limits.q_min.size, "hold.joint_stiffness")


def _per_joint(value: float | list[float], n: int, field: str) -> np.ndarray:
    """One value per joint from a config's one-for-all or per-joint value."""
    a = np.asarray(value, dtype=float)
    if a.ndim == 0:
        return np.full(n, float(a))
    if a.shape != (n,):
        raise ConfigError("guide config", [f"{field}: {a.size} values for {n} joints"])
    return a


def feedforward_stiffness(cfg: GuideConfig, limits: JointLimits) -> np.ndarray:
    """The stiffness the deflection feed-forward divides the load by [N·m/rad], per joint:
    the transmission's (``hold.joint_stiffness``) in series with the position servo's
    (``hold.servo_stiffness``), 1 / (1 / K + 1 / K_servo); the transmission's alone when the
    servo has no static error.

    Under the hand's load a motor-sensing arm yields twice: the transmission winds (the link
    estimate sees it) and the servo gives way by load / K_servo (the motor moves off its
    command). The feed-forward commands both away; the hold loop corrects only what is left,
    at its bandwidth.
    """
    k = joint_stiffness(cfg, limits)
    if cfg.hold.servo_stiffness is None:
        return k
    servo = _per_joint(cfg.hold.servo_stiffness, k.size, "hold.servo_stiffness")
    return 1.0 / (1.0 / k + 1.0 / servo)


def servo_lag(cfg: GuideConfig, limits: JointLimits) -> controller.ServoLagParams | None:
    """The servo-lag feed-forward's parameters, eq. (S4), per joint; None where the config
    gives none.

    Raises:
        ConfigError: a list of the wrong length.
    """
    hold = cfg.hold
    if hold.servo_lag_coulomb is None or hold.servo_lag_velocity is None:
        return None
    n = limits.q_min.size
    return controller.ServoLagParams(
        coulomb=_per_joint(hold.servo_lag_coulomb, n, "hold.servo_lag_coulomb"),
        velocity=_per_joint(hold.servo_lag_velocity, n, "hold.servo_lag_velocity"),
        smoothing=hold.servo_lag_smoothing,
    )


def joint_estimate(
    cfg: GuideConfig, robot: RobotDriver, limits: JointLimits
) -> Callable[[RobotState], np.ndarray] | None:
    """Where the control law takes the joints to be: on a robot that senses its motors, the
    link side from the joint torques (eq. (E1), ``hold.link_estimate``); else the reading."""
    if robot.joint_sensing != "motor" or not cfg.hold.link_estimate:
        return None
    return LinkSideJoints(
        joint_stiffness(cfg, limits),
        cfg.hold.link_estimate_cutoff_hz,
        1.0 / cfg.rate_hz,
        cfg.hold.link_estimate_filter,
    )


class LinkSideJoints:
    """The link-side joints from a motor-sensing robot's states, tick by tick: eq. (E1) with
    the joint torques low-passed, by a first-order filter
    (:func:`hgcli.core.elasticity.filtered_link_positions`) or a second-order Butterworth one
    (:func:`hgcli.core.elasticity.butterworth_step`, eq. (E2))."""

    def __init__(
        self,
        stiffness: np.ndarray,
        cutoff_hz: float,
        dt: float,
        kind: Literal["first-order", "butterworth"],
    ) -> None:
        self.stiffness = stiffness
        self.kind = kind
        if kind == "butterworth":
            self.phi = elasticity.butterworth_coefficients(cutoff_hz, dt)
        else:
            self.gain = elasticity.lowpass_gain(cutoff_hz, dt)
        self.tau: np.ndarray | None = None
        self._state: tuple[list[float], list[float], list[float]] | None = None

    def __call__(self, state: RobotState) -> np.ndarray:
        if self.kind == "butterworth":
            return self._butterworth(state)
        if self.tau is None:  # start from the first reading: no jump of the estimate
            self.tau = np.asarray(state.tau_measured, dtype=float).copy()
        q, self.tau = elasticity.filtered_link_positions(
            state.q, self.tau, state.tau_measured, self.stiffness, self.gain
        )
        return q

    def _butterworth(self, state: RobotState) -> np.ndarray:
        """Eq. (E2) then (E1), joint by joint on Python floats: the products and sums of
        :func:`~hgcli.core.elasticity.butterworth_step` and
        :func:`~hgcli.core.elasticity.link_positions` in their order, so the same bits
        (tests/test_elasticity.py), in half the time of seven-element numpy calls."""
        u = np.asarray(state.tau_measured, dtype=float).tolist()
        if self._state is None:  # start from the first reading, at rest: no jump
            k = np.broadcast_to(np.asarray(self.stiffness, dtype=float), (len(u),)).tolist()
            self._state = (list(u), [0.0] * len(u), k)
        tau, rate, k = self._state
        p11, p12, p21, p22 = self.phi
        q = np.asarray(state.q, dtype=float).tolist()
        for i, ui in enumerate(u):
            e, r = tau[i] - ui, rate[i]
            tau[i] = t = ui + p11 * e + p12 * r
            rate[i] = p21 * e + p22 * r
            q[i] = q[i] + t / k[i]
        return np.array(q)


def make_kinematics(tool: ToolConfig, model_path: Path | None = None) -> Kinematics:
    return Kinematics(
        T_flange_tcp=tool.tcp.matrix(), T_flange_sensor=tool.sensor.matrix(), model_path=model_path
    )


def options_from(path: Path | None) -> dict[str, Any]:
    return read_toml(path) if path is not None else {}


@dataclass
class Plugins:
    robot: RobotDriver
    source: WrenchSource


def make_plugins(
    robot_name: str,
    wrench_name: str,
    context: PluginContext,
    robot_options: dict[str, Any],
    wrench_options: dict[str, Any],
) -> Plugins:
    """Look up, validate and construct both plugins (nothing is opened yet)."""
    robot_cls = registry.load("robot", robot_name)
    source_cls = registry.load("wrench", wrench_name)
    robot = robot_cls.from_options(robot_options, context)
    source = source_cls.from_options(wrench_options, context)
    return Plugins(robot, source)


def joint_limits(robot: RobotDriver) -> JointLimits:
    return robot.robot_model.limits
