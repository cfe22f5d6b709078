"""The `sim` robot: an arm in MuJoCo, position-controlled as in FRI position mode.

Physics: the robot model's MJCF (option ``model``: the shipped ``iiwa7`` by default, ``ur5e``, or
the path of any MJCF that follows the conventions of ``hgcli.api.read_robot_model``) with the
tool of the tool config written into its tool body; joint servos of stiffness ``stiffness``
[N·m/rad], critically damped, arm gravity compensated, tool gravity not (profile ideal; the
realistic profile is the faithful twin of hg_sim.twin). A simulated operator (a scenario) pushes
the tool at its grip point; with ``viewer = true`` MuJoCo's viewer opens and a person drags the
tool with the mouse instead (double-click the tool, Ctrl + right-drag), which the sensor feels.

Reported torques follow the contract of :class:`hgcli.plugin_api.RobotState`:
tau_external = J^T w_ext (the generalized forces the external wrenches exert on the joints:
the tool's weight and the hand), tau_measured = tau_model + tau_external with tau_model the
arm's own gravity load, as the iiwa reports when no load data is set.
"""

from __future__ import annotations

import logging
import time
from pathlib import Path
from typing import Any, Literal

import mujoco
import numpy as np
from pydantic import Field

from hgcli.api import (
    ConfigError,
    DriverError,
    HgError,
    PluginContext,
    RobotDriver,
    RobotState,
    Strict,
    ToolConfig,
    Truth,
    Wrench,
    WrenchSample,
    load_config,
    load_tool,
    matrix_to_quat_wxyz,
    model_path_for,
    read_robot_model,
)

from .operator import HandConfig, Operator, Scenario
from .twin import (
    RobotGravityModel,
    TwinArm,
    TwinConfig,
    joint_errors,
    two_mass_mjcf,
    with_fixture,
)

log = logging.getLogger(__name__)


class SimConfig(Strict):
    profile: Literal["ideal", "realistic"] = Field(
        "realistic",
        description="realistic: the faithful twin (motor-side sensing, elastic transmission, "
        "finite servo bandwidth, gravity model and sensor errors; hg_sim.twin); ideal: rigid "
        "joints behind ideal servos, the true joint angles reported",
    )
    twin: TwinConfig = Field(
        default_factory=TwinConfig, description="the realistic profile's parameters"
    )
    model: str = Field(
        "iiwa7", description="robot model: a shipped name (iiwa7, ur5e) or an MJCF file"
    )
    stiffness: float = Field(1.0e4, gt=0.0, description="joint servo stiffness [N m/rad]")
    substeps: int = Field(4, ge=1, le=50, description="physics steps per control tick")
    start_q_deg: list[float] | None = Field(
        None, min_length=1, description="start posture [deg]; default the model's home"
    )
    tool: str | None = Field(
        None, description="physical tool (name or file); default: the guided one"
    )
    torque_noise: float = Field(0.05, ge=0.0, description="joint torque noise std [N m]")
    viewer: bool = False
    settle_time: float = Field(1.0, ge=0.0, description="physics run before t = 0 [s]")
    damping_ratio: float = Field(
        1.0, gt=0.0, le=5.0, description="servo damping ratio, set at the start pose"
    )
    velocity_feedforward: bool = Field(
        True, description="servo adds kv * (commanded joint speed), as industrial servos do"
    )
    acceleration_feedforward: bool = Field(
        True, description="servo adds M(q) * (commanded joint acceleration)"
    )


def _site(model: mujoco.MjModel, name: str) -> int:
    return mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_SITE, name)


def build_model(
    tool: ToolConfig, stiffness: float, timestep: float, model_path: Path | None = None
) -> mujoco.MjModel:
    """Load the MJCF and write the tool, the stiffness and the time step into it."""
    model = mujoco.MjModel.from_xml_path(str(model_path_for(model_path)))
    model.opt.timestep = timestep
    write_tool(model, tool)
    # Servo stiffness and critical damping for it: kv = 2 sqrt(kp * I_eff), I_eff from the
    # model's own dampratio compilation scaled to the new kp.
    old_kp = model.actuator_gainprm[:, 0].copy()
    model.actuator_gainprm[:, 0] = stiffness
    model.actuator_biasprm[:, 1] = -stiffness
    model.actuator_biasprm[:, 2] *= np.sqrt(stiffness / old_kp)
    mujoco.mj_setConst(model, mujoco.MjData(model))
    return model


def write_tool(model: mujoco.MjModel, tool: ToolConfig) -> None:
    """Write the tool config's mass, centre of mass, inertia and sites into the tool body."""
    body = mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_BODY, "tool")
    T_fs = tool.sensor.matrix()
    model.body_mass[body] = tool.mass
    model.body_ipos[body] = T_fs[:3, :3] @ np.asarray(tool.com) + T_fs[:3, 3]
    model.body_inertia[body] = tool.inertia
    model.body_iquat[body] = [1, 0, 0, 0]
    sensor = _site(model, "ft_sensor")
    model.site_pos[sensor] = T_fs[:3, 3]
    model.site_quat[sensor] = matrix_to_quat_wxyz(T_fs[:3, :3])
    T_ft = tool.tcp.matrix()
    model.site_pos[_site(model, "tcp")] = T_ft[:3, 3]
    model.site_quat[_site(model, "tcp")] = matrix_to_quat_wxyz(T_ft[:3, :3])
    model.site_pos[_site(model, "grip")] = tool.grip
    # Tool geometry: a cylinder from the flange to the TCP.
    geom = mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_GEOM, "tool")
    length = max(float(np.linalg.norm(T_ft[:3, 3])), 0.02)
    model.geom_size[geom][1] = length / 2
    model.geom_pos[geom] = T_ft[:3, 3] / 2
    axis = T_ft[:3, 3] / length if np.linalg.norm(T_ft[:3, 3]) > 0 else np.array([0, 0, 1.0])
    z = np.array([0.0, 0.0, 1.0])
    v = np.cross(z, axis)
    if np.linalg.norm(v) > 1e-9:
        angle = np.arccos(np.clip(np.dot(z, axis), -1, 1))
        v = v / np.linalg.norm(v) * np.sin(angle / 2)
        model.geom_quat[geom] = [np.cos(angle / 2), *v]


def set_servo_damping(
    model: mujoco.MjModel, data: mujoco.MjData, stiffness: float, ratio: float
) -> None:
    """kv_i = 2 ratio sqrt(kp M_ii(q)): each servo critically damped (ratio 1) at pose data.qpos,
    with M the joint-space inertia (armature and tool included)."""
    mujoco.mj_forward(model, data)
    M = np.zeros((model.nv, model.nv))
    mujoco.mj_fullM(model, data, M)
    model.actuator_biasprm[:, 2] = -2.0 * ratio * np.sqrt(stiffness * np.diag(M))


class SimRobot(RobotDriver):
    """MuJoCo simulation of an arm with a flange F/T sensor and a simulated operator."""

    Config = SimConfig

    def __init__(self, config: SimConfig, context: PluginContext) -> None:  # type: ignore[override]
        super().__init__(config, context)
        self.cfg = config
        try:
            self.model_path = model_path_for(config.model)
            self._n = read_robot_model(self.model_path).n_joints  # checks the file now
            # The twin reports motor-side joints, as an iiwa does; the ideal arm the link side.
            self.joint_sensing = "motor" if config.profile == "realistic" else "link"
        except HgError as err:
            raise ConfigError("sim options", [f"model = {config.model!r}: {err}"]) from err
        if config.start_q_deg is not None and len(config.start_q_deg) != self._n:
            raise ConfigError(
                "sim options",
                [f"start_q_deg: {len(config.start_q_deg)} values for the {self._n} joints of "
                 f"{config.model}"],
            )
        if config.tool is not None:
            self.tool = load_tool(config.tool)
        else:
            self.tool = context.tool
        self.scenario: Scenario | None = None
        if context.scenario is not None:
            self.scenario = load_config(Scenario, context.scenario)
        self.rng = np.random.default_rng(context.seed + 1)
        self.period = context.period
        self._viewer: Any = None
        self._commanded = False

    # -- life cycle -------------------------------------------------------------------------
    def _open(self) -> None:
        q0 = self._start_posture()
        self._twin: TwinArm | None = None
        if self.cfg.profile == "realistic":
            self._open_twin(q0)
        else:
            self._open_ideal(q0)
        self._sensor_site = _site(self.model, "ft_sensor")
        self._tcp_site = _site(self.model, "tcp")
        self._grip_site = _site(self.model, "grip")
        self._tool_body = mujoco.mj_name2id(self.model, mujoco.mjtObj.mjOBJ_BODY, "tool")
        self._force_adr = self.model.sensor_adr[
            mujoco.mj_name2id(self.model, mujoco.mjtObj.mjOBJ_SENSOR, "ft_force")
        ]
        self._torque_adr = self.model.sensor_adr[
            mujoco.mj_name2id(self.model, mujoco.mjtObj.mjOBJ_SENSOR, "ft_torque")
        ]
        self.operator = self._make_operator()
        self.operator_done = self.operator is None
        self._events: list[str] = []
        self._hand = np.zeros(6)
        if self.cfg.viewer:
            from mujoco import viewer as mj_viewer

            self._viewer = mj_viewer.launch_passive(self.model, self.data)
            self._wall0 = time.perf_counter()
        self._state = self._make_state()

    def _make_operator(self) -> Operator | None:
        """The scenario's operator; on the realistic profile a human hand (compliant, off the
        grip point, with involuntary moments) unless the scenario sets its own ``[hand]``."""
        if self.scenario is None:
            return None
        p, R = self.tcp_pose()
        grip_in_tcp = R.T @ (self.data.site_xpos[self._grip_site] - p)
        hand = None
        if self.cfg.profile == "realistic" and "hand" not in self.scenario.model_fields_set:
            hand = HandConfig.REALISTIC
        return Operator(self.scenario, self.context.seed, grip_in_tcp=grip_in_tcp, hand=hand)

    def _start_posture(self) -> np.ndarray:
        start = self.cfg.start_q_deg
        if start is None and self.scenario is not None and self.scenario.start_q_deg:
            if len(self.scenario.start_q_deg) == self._n:
                start = self.scenario.start_q_deg
            else:  # a posture of another arm: this one starts at its home
                log.info("sim: the scenario's start posture is not for a %d-joint arm", self._n)
        q0 = np.deg2rad(start) if start is not None else self.robot_model.home.copy()
        limits = self.robot_model.limits
        if np.any(q0 < limits.q_min) or np.any(q0 > limits.q_max):
            raise ConfigError(
                "start_q_deg", [f"{np.degrees(q0).round(1).tolist()} outside the joint ranges"]
            )
        return q0

    def _open_ideal(self, q0: np.ndarray) -> None:
        self.model = build_model(
            self.tool, self.cfg.stiffness, self.period / self.cfg.substeps, self.model_path
        )
        self.data = mujoco.MjData(self.model)
        self.data.qpos[:] = q0
        self.data.ctrl[:] = q0
        set_servo_damping(self.model, self.data, self.cfg.stiffness, self.cfg.damping_ratio)
        self._kv = -self.model.actuator_biasprm[:, 2].copy()
        self._ctrl_from = q0.copy()
        self._ctrl_to = q0.copy()
        self._lead = np.zeros(self._n)
        self._qdot_cmd = np.zeros(self._n)
        self._qddot_cmd = np.zeros(self._n)
        self._accel_alpha = 1.0 - np.exp(-2.0 * np.pi * 30.0 * self.period)
        n = self.cfg.substeps
        self._fractions = (np.arange(1, n + 1) / n)[:, None]  # i / n, a column
        self._inertial = np.zeros(self.model.nv)
        # Let the tool's weight settle on the servos before t = 0.
        for _ in range(int(self.cfg.settle_time / self.model.opt.timestep)):
            mujoco.mj_step(self.model, self.data)
        self.data.time = 0.0
        mujoco.mj_forward(self.model, self.data)

    def _open_twin(self, q0: np.ndarray) -> None:
        cfg = self.cfg.twin
        names = self.robot_model.joint_names
        rng = np.random.default_rng(self.context.seed + 11)
        try:
            errors = joint_errors(cfg.stiffness_error, cfg.stiffness_spread, self._n, rng)
        except ValueError as err:
            raise ConfigError("sim options", [f"twin.{err}"]) from err
        stiffness = cfg.transmission_stiffness * (1.0 + errors)
        lengths = rng.uniform(-cfg.link_length_error, cfg.link_length_error, self._n)
        masses = rng.uniform(-cfg.gravity_model_error, cfg.gravity_model_error, 64)
        xml = two_mass_mjcf(
            Path(self.model_path).read_text(encoding="utf-8"), names, stiffness,
            cfg.transmission_damping, (cfg.coulomb_friction, cfg.viscous_friction), lengths,
        )
        if cfg.fixture:
            xml = with_fixture(xml)
        self.model = mujoco.MjModel.from_xml_string(xml)
        self.model.opt.timestep = self.period / self.cfg.substeps
        write_tool(self.model, self.tool)
        mujoco.mj_setConst(self.model, mujoco.MjData(self.model))  # the tool's mass, everywhere
        self._twin = TwinArm(
            self.model, names, cfg, RobotGravityModel(self.model_path, masses), stiffness,
            self.period, self.cfg.substeps, np.random.default_rng(self.context.seed + 12),
        )
        self.data = self._twin.data
        self._twin.start(q0, self.cfg.settle_time)
        self.true_stiffness = stiffness
        # The position servo's proportional gain per motor, tuned at the start pose: its
        # stiffness against a load (what hg calibrate --joint-stiffness identifies, eq. (S3)).
        self.true_servo_stiffness = self._twin.kp.copy()

    def _close(self) -> None:
        if self._viewer is not None:
            self._viewer.close()
            self._viewer = None

    # -- driver interface -------------------------------------------------------------------
    def read(self) -> RobotState:
        if self._commanded:
            self._advance()
            self._commanded = False
        self._state = self._make_state()
        return self._state

    def command(self, q: np.ndarray) -> None:
        q = np.asarray(q, dtype=float)
        if q.shape != (self._n,) or not np.isfinite(q).all():
            raise DriverError(
                f"joint command must be {self._n} finite values, got {q.tolist()}"
            )
        self._commanded = True
        if self._twin is not None:
            self._twin.command(q)
            return
        # Servo feed-forward of the commanded speed (kv q_dot_c) and acceleration (M q_ddot_c),
        # as industrial position servos have, so that a moving command is tracked without the
        # lag of a pure PD servo. It is applied as a lead of the actuator's set-point,
        # (kv q_dot_c + M q_ddot_c) / kp, so the actuator's torque limit bounds the total.
        qdot_cmd = (q - self._ctrl_to) / self.period
        lead = np.zeros(self.model.nv)
        if self.cfg.velocity_feedforward:
            lead += self._kv * qdot_cmd
        if self.cfg.acceleration_feedforward:
            # Differentiating a command twice amplifies its tick-to-tick jitter: low-pass it.
            qddot_raw = (qdot_cmd - self._qdot_cmd) / self.period
            self._qddot_cmd += self._accel_alpha * (qddot_raw - self._qddot_cmd)
            mujoco.mj_mulM(self.model, self.data, self._inertial, self._qddot_cmd)
            lead += self._inertial
        self._qdot_cmd = qdot_cmd
        self._lead = lead / self.cfg.stiffness
        self._ctrl_from = self._ctrl_to
        self._ctrl_to = q.copy()

    def last_state(self) -> RobotState:
        return self._state

    def flange_wrench(self) -> WrenchSample:
        if self._twin is not None:
            t, reading = self._twin.ft.newest()
            return WrenchSample(Wrench(reading[:3].copy(), reading[3:].copy()), t)
        return WrenchSample(Wrench.from_array(self._physics_wrench()), float(self.data.time))

    def _physics_wrench(self) -> np.ndarray:
        # MuJoCo reports the force the parent exerts on the tool; hgcli's sensors report the
        # tool's wrench on the sensor: the opposite.
        f = -self.data.sensordata[self._force_adr : self._force_adr + 3]
        tau = -self.data.sensordata[self._torque_adr : self._torque_adr + 3]
        return np.concatenate([f, tau])

    def status(self) -> dict[str, Any]:
        return {
            "simulated_time_s": float(self.data.time),
            "model": self.cfg.model,
            "profile": self.cfg.profile,
            "stiffness": self.cfg.stiffness,
            "substeps": self.cfg.substeps,
            "tool_mass": self.tool.mass,
            **(
                {"transmission_stiffness": self.true_stiffness.round(1).tolist()}
                if self._twin is not None
                else {}
            ),
        }

    # -- simulation -------------------------------------------------------------------------
    def _advance(self) -> None:
        # The servo interpolates the command linearly over the period, as the robot's own
        # interpolator does: a staircase would shake the tool with every tick.
        # The operator's hand is updated once per control period (1 kHz is far above what a
        # hand does); the servo command is interpolated at every physics step.
        if self.operator is not None:
            self._apply_operator()
        if self._twin is not None:
            self._twin.advance()
            self._sync_viewer()
            return
        # Every substep's set-point at once, with the arithmetic of
        # ctrl_from + (ctrl_to - ctrl_from) * (i / n) + lead for i = 1 ... n, element by element.
        setpoints = (
            self._ctrl_from + (self._ctrl_to - self._ctrl_from) * self._fractions + self._lead
        )
        model, data, ctrl = self.model, self.data, self.data.ctrl
        for setpoint in setpoints:
            ctrl[:] = setpoint
            mujoco.mj_step(model, data)
        self._sync_viewer()

    def _sync_viewer(self) -> None:
        if self._viewer is not None:
            if not self._viewer.is_running():
                raise DriverError("the MuJoCo viewer was closed")
            self._viewer.sync()
            lag = self.data.time - (time.perf_counter() - self._wall0)
            if lag > 0:
                time.sleep(lag)

    def tcp_pose(self) -> tuple[np.ndarray, np.ndarray]:
        """Ground-truth TCP pose from the physics (position [m], rotation matrix)."""
        return (
            self.data.site_xpos[self._tcp_site].copy(),
            self.data.site_xmat[self._tcp_site].reshape(3, 3).copy(),
        )

    def _apply_operator(self) -> None:
        assert self.operator is not None
        p, R = self.tcp_pose()
        hand = self.operator.wrench(float(self.data.time), p, R)
        self._events.extend(hand.events)
        self.operator_done = hand.done
        grip = self.data.site_xpos[self._grip_site]
        com = self.data.xipos[self._tool_body]
        # xfrc_applied acts at the body's centre of mass: move the grip force there. The cross
        # product is cross()'s, on Python floats (the same products and differences).
        (ax, ay, az), (bx, by, bz) = (grip - com).tolist(), hand.force.tolist()
        torque = hand.moment + np.array([ay * bz - az * by, az * bx - ax * bz, ax * by - ay * bx])
        self.data.xfrc_applied[self._tool_body] = np.concatenate([hand.force, torque])
        self._hand = np.concatenate([hand.force, hand.moment])

    @property
    def finished(self) -> str | None:
        if self.operator is not None and self.operator_done:
            return "scenario complete"
        return None

    @property
    def applied_hand_wrench(self) -> np.ndarray:
        """The operator's wrench of the last step (base frame, at the grip point) [N, N·m]."""
        return self._hand.copy()

    def _truth(self) -> Truth:
        p, R = self.tcp_pose()
        return Truth(p, matrix_to_quat_wxyz(R), self._hand.copy() if self.operator else None)

    def _make_state(self) -> RobotState:
        if self._twin is not None:
            self._twin.ft.record(float(self.data.time), self._physics_wrench())
            events = tuple(self._events)
            self._events = []
            hand = self._hand.copy() if self.operator is not None else None
            return self._twin.state(float(self.data.time), events, hand)
        tau_ext = -self.data.qfrc_actuator.copy()
        tau_model = -self.data.qfrc_gravcomp.copy()
        noise = (
            self.rng.normal(0.0, self.cfg.torque_noise, self._n) if self.cfg.torque_noise else 0.0
        )
        events = tuple(self._events)
        self._events = []
        return RobotState(
            time=float(self.data.time),
            q=self.data.qpos.copy(),
            tau_measured=tau_model + tau_ext + noise,
            tau_external=tau_ext + noise,
            events=events,
            q_commanded=self._ctrl_to.copy(),
            truth=self._truth(),
        )
