"""The faithful twin: an arm that senses only what a real LBR iiwa senses.

The physics (MuJoCo) is the arm's own MJCF rewritten with two masses per joint: a motor side
(the rotor, the joint's armature, Coulomb and viscous friction in the gears) and the link side,
joined by an elastic transmission (stiffness per joint, optionally softer near zero torque, light
damping between the two sides, not to ground). The geometry stays the model file's; only the
chain gains a rotor body per joint.

The robot reports what a real one does (Chawda and Niemeyer, "Toward torque control of a KUKA
LBR iiwa for physical human-robot interaction", IROS 2017):

- joint positions on the **motor side**, with a zero offset per joint, noise and quantization
  (the link side stays the simulator's secret);
- joint torques **of the transmission** (its torque sensors are the elastic element), with an
  offset and noise per joint; the external-torque estimate is that minus the robot's own
  gravity model, which differs from the physics by a few per cent per link, plus a periodic
  position-dependent ripple;
- the command it is executing (the interpolated position).

The robot's position loop: each command is delayed by ``delay_cycles`` control periods, then
interpolated linearly over a period, as FRI does, and tracked on the motor side by a PD servo
of bandwidth ``servo_bandwidth_hz`` (gains from the robot's own rigid model at the start pose),
with the robot's gravity model as feed-forward. No feed-forward from the simulator's true
inertia or from the controller's internal signals. The arm's weight loads the physics (no free
gravity compensation): where the robot's gravity model is wrong, the arm sags.

Link lengths of the physics differ from the model file by up to ``link_length_error`` (the
controller's kinematic model is the file): the controller's model is off by as much as a real
robot's nominal model is.

Every parameter, its range and its source: ``configs/sim/realistic.toml`` and
``docs/simulation.md``.
"""

from __future__ import annotations

import xml.etree.ElementTree as ET
from dataclasses import dataclass
from pathlib import Path

import mujoco
import numpy as np
from numpy.typing import NDArray
from pydantic import Field

from hgcli.api import RobotState, Strict, Truth, matrix_to_quat_wxyz

Array = NDArray[np.float64]

_mj_kinematics, _mj_compos, _mj_rne, _mj_step = (
    mujoco.mj_kinematics, mujoco.mj_comPos, mujoco.mj_rne, mujoco.mj_step)

ORIENTATION_ATTRS = ("quat", "euler", "axisangle", "xyaxes", "zaxis")
DERIVATIVE_CUTOFF_HZ = 20.0  # the robot's filter of joint speed and acceleration (assumed)


class TwinConfig(Strict):
    """The twin's parameters. Defaults are the realistic profile's (``configs/sim/realistic.toml``
    says the range and source of each)."""

    transmission_stiffness: float = Field(
        1.0e4, gt=0.0, description="nominal transmission stiffness per joint [N m/rad]"
    )
    stiffness_error: float | list[float] | None = Field(
        None,
        description="relative error of each joint's true stiffness from the nominal: a value "
        "for all, a list per joint, or None: drawn per joint and seed in +-stiffness_spread",
    )
    stiffness_spread: float = Field(0.3, ge=0.0, lt=1.0, description="see stiffness_error")
    softening: float = Field(
        0.2, ge=0.0, lt=1.0, description="stiffness lost at zero torque (fraction)"
    )
    softening_torque: float = Field(
        5.0, gt=0.0, description="torque over which the softening fades [N m]"
    )
    transmission_damping: float = Field(
        10.0, ge=0.0, description="damping between motor and link [N m s/rad]"
    )
    coulomb_friction: float = Field(1.0, ge=0.0, description="motor-side Coulomb friction [N m]")
    viscous_friction: float = Field(
        0.5, ge=0.0, description="motor-side viscous friction [N m s/rad]"
    )
    servo_bandwidth_hz: float = Field(
        20.0, gt=0.0, le=200.0, description="motor-side position loop bandwidth [Hz]"
    )
    servo_damping_ratio: float = Field(1.0, gt=0.0, le=5.0)
    delay_cycles: int = Field(1, ge=0, le=10, description="command delay [control periods]")
    gravity_model_error: float = Field(
        0.02, ge=0.0, lt=0.5, description="the robot's link masses off by up to this fraction"
    )
    encoder_resolution: float = Field(1e-5, ge=0.0, description="quantization step [rad]")
    encoder_noise: float = Field(2e-6, ge=0.0, description="position noise std [rad]")
    joint_offset_deg: float = Field(
        0.01, ge=0.0, description="zero offsets up to this per joint [deg]"
    )
    link_length_error: float = Field(
        1e-4, ge=0.0, description="physics link lengths off by up to this [m]"
    )
    torque_offset: float = Field(0.2, ge=0.0, description="torque sensor offsets std [N m]")
    torque_noise: float = Field(0.1, ge=0.0, description="torque sensor noise std [N m]")
    torque_ripple: float = Field(
        0.1, ge=0.0, description="periodic error of the external torque estimate [N m]"
    )
    ft_gain_error: float = Field(
        0.015, ge=0.0, lt=0.2, description="F/T calibration error per axis, up to (fraction)"
    )
    ft_force_drift: float = Field(0.2, ge=0.0, description="F/T force bias drift [N/min]")
    ft_torque_drift: float = Field(
        0.005, ge=0.0, description="F/T torque bias drift [N m/min]"
    )
    ft_force_noise: float = Field(
        0.03, ge=0.0, description="coloured F/T force noise std [N]"
    )
    ft_torque_noise: float = Field(
        0.001, ge=0.0, description="coloured F/T torque noise std [N m]"
    )
    ft_noise_cutoff_hz: float = Field(
        50.0, gt=0.0, description="the sensor's filter: the noise's bandwidth [Hz]"
    )
    ft_latency_cycles: int = Field(
        1, ge=0, le=20, description="F/T sample latency [control periods]"
    )
    fixture: bool = Field(
        False,
        description="the tool clamped in a rigid fixture at the start pose (a weld of the tool "
        "body to the world, about 1e8 N/m): the set-up of hg calibrate --joint-stiffness",
    )


#: The fixture's constraint: stiff enough that a 40 N wrench moves the tool by about 1 um
#: (measured), 40x stiffer than the arm's own joints seen at the TCP.
FIXTURE_SOLREF = "0.0005 1"
FIXTURE_SOLIMP = "0.99 0.9999 0.0001 0.5 2"


def with_fixture(xml_text: str) -> str:
    """The MJCF with a fixture: a mocap body ``fixture`` and an inactive weld of the body
    ``tool`` to it (:meth:`TwinArm.clamp` places the fixture at the tool and activates it)."""
    root = ET.fromstring(xml_text)
    world = root.find("worldbody")
    if world is None or not any(b.get("name") == "tool" for b in root.iter("body")):
        raise ValueError("the model has no body named 'tool' to clamp")
    ET.SubElement(world, "body", name="fixture", mocap="true")
    equality = root.find("equality")
    if equality is None:
        equality = ET.SubElement(root, "equality")
    ET.SubElement(equality, "weld", name="fixture", body1="tool", body2="fixture",
                  relpose="0 0 0 1 0 0 0", active="false", solref=FIXTURE_SOLREF,
                  solimp=FIXTURE_SOLIMP)
    return ET.tostring(root, encoding="unicode")


def joint_errors(value: float | list[float] | None, spread: float, n: int,
                 rng: np.random.Generator) -> Array:
    """Per-joint relative errors: given for all, given per joint, or drawn in +-spread."""
    if value is None:
        return rng.uniform(-spread, spread, n)
    errors = np.broadcast_to(np.asarray(value, dtype=float), (n,)) if np.ndim(value) == 0 else (
        np.asarray(value, dtype=float))
    if errors.shape != (n,):
        raise ValueError(f"stiffness_error has {errors.size} values for {n} joints")
    return errors.copy()


def two_mass_mjcf(xml_text: str, joints: tuple[str, ...], stiffness: Array, damping: float,
                  friction: tuple[float, float], length_errors: Array) -> str:
    """The MJCF with each named hinge split into a motor side and an elastic link side.

    Each body B carrying joint J becomes a rotor body ``B_motor`` (joint J: the motor side, with
    J's range and armature, and the friction) holding B (joint ``J_link``: the transmission, of
    the given stiffness and damping). Gravity compensation and keyframes are removed (the arm's
    weight loads the physics; the state has twice the joints). ``length_errors`` [m] lengthen
    each joint body's offset from its parent along that offset.
    """
    root = ET.fromstring(xml_text)
    parent = {child: p for p in root.iter() for child in p}
    for body in root.iter("body"):
        body.attrib.pop("gravcomp", None)
    for keyframe in list(root.iter("keyframe")):
        parent[keyframe].remove(keyframe)
    coulomb, viscous = friction
    for i, name in enumerate(joints):
        joint = next(j for j in root.iter("joint") if j.get("name") == name)
        body = parent[joint]
        outer = parent[body]
        pos = np.array([float(v) for v in body.get("pos", "0 0 0").split()])
        norm = float(np.linalg.norm(pos))
        if norm > 0.0:
            pos = pos + length_errors[i] * pos / norm
        rotor = ET.Element("body", name=f"{body.get('name', name)}_motor",
                           pos=" ".join(repr(float(v)) for v in pos))
        for attr in ORIENTATION_ATTRS:
            if attr in body.attrib:
                rotor.set(attr, body.attrib.pop(attr))
        body.set("pos", "0 0 0")
        ET.SubElement(rotor, "inertial", pos="0 0 0", mass="0.001",
                      diaginertia="1e-6 1e-6 1e-6")
        body.remove(joint)
        joint.set("damping", repr(viscous))
        joint.set("frictionloss", repr(coulomb))
        rotor.append(joint)
        link = ET.Element("joint", name=f"{name}_link", type="hinge",
                          axis=joint.get("axis", "0 0 1"), pos=joint.get("pos", "0 0 0"),
                          stiffness=repr(float(stiffness[i])), damping=repr(damping),
                          armature="0", limited="false", frictionloss="0")
        body.insert(0, link)
        index = list(outer).index(body)
        outer.remove(body)
        outer.insert(index, rotor)
        rotor.append(body)
    return ET.tostring(root, encoding="unicode")


@dataclass
class TwinIndices:
    """Where the motor and link sides are in the twin's state vectors."""

    motor_qpos: NDArray[np.int64]
    motor_dof: NDArray[np.int64]
    link_qpos: NDArray[np.int64]
    link_dof: NDArray[np.int64]


def indices(model: mujoco.MjModel, joints: tuple[str, ...]) -> TwinIndices:
    def ids(names: list[str]) -> NDArray[np.int64]:
        return np.array([mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_JOINT, n) for n in names])

    motor = ids(list(joints))
    link = ids([f"{j}_link" for j in joints])
    return TwinIndices(model.jnt_qposadr[motor], model.jnt_dofadr[motor],
                       model.jnt_qposadr[link], model.jnt_dofadr[link])


def as_slice(index: NDArray[np.int64]) -> slice | NDArray[np.int64]:
    """A slice that selects the same elements as ``index`` when they are evenly spaced (a
    view, no copy, when reading; what :func:`two_mass_mjcf` makes: motor and link sides
    alternate), else ``index`` itself."""
    if len(index) >= 2:
        step = int(index[1] - index[0])
        if step > 0 and np.array_equal(index, index[0] + step * np.arange(len(index))):
            return slice(int(index[0]), int(index[-1]) + 1, step)
    return index


class RobotGravityModel:
    """The robot's own rigid-body model of the arm's weight: the model file's links with masses
    off by a few per cent, no tool (as with no load data set)."""

    def __init__(self, model_path: Path, mass_errors: Array) -> None:
        text = Path(model_path).read_text(encoding="utf-8")
        root = ET.fromstring(text)
        for body in root.iter("body"):
            body.attrib.pop("gravcomp", None)
        self.model = mujoco.MjModel.from_xml_string(ET.tostring(root, encoding="unicode"))
        # The rotors' inertia is on the motor side of the torque sensors: the link-side model
        # the external-torque estimate subtracts has none (inertia_diagonal adds it back).
        self.armature = self.model.dof_armature.copy()
        self.model.dof_armature[:] = 0.0
        tool = mujoco.mj_name2id(self.model, mujoco.mjtObj.mjOBJ_BODY, "tool")
        if tool >= 0:
            self.model.body_mass[tool] = 0.0
            self.model.body_inertia[tool] = 0.0
        arm = [b for b in range(1, self.model.nbody) if b != tool and self.model.body_mass[b] > 0]
        for k, b in enumerate(arm):
            self.model.body_mass[b] *= 1.0 + mass_errors[k % len(mass_errors)]
        self.data = mujoco.MjData(self.model)
        # A second state for torque(), always at rest: its velocity terms (cvel, cdof_dot)
        # are computed once, zero, and stay so.
        self._static = mujoco.MjData(self.model)
        mujoco.mj_forward(self.model, self._static)
        self._bias = np.zeros(self.model.nv)

    def torque(self, q: Array) -> Array:
        """The joint torques that hold the arm still at ``q`` [N·m] (= minus gravity's
        generalized force, in this model).

        Only what the bias force needs is computed (positions, composite inertias, then the
        recursive Newton-Euler pass at zero velocity): the numbers of ``mj_forward``'s
        ``qfrc_bias``, bit for bit, at less than half its cost. It runs at every physics step.
        """
        d = self._static
        d.qpos[:] = q
        mujoco.mj_kinematics(self.model, d)
        mujoco.mj_comPos(self.model, d)
        mujoco.mj_rne(self.model, d, 0, self._bias)
        return self._bias.copy()

    def inverse_dynamics(self, q: Array, qd: Array, qdd: Array) -> Array:
        """The joint torques this model says move the arm as (q, qd, qdd) [N·m]: inertia,
        Coriolis and gravity (friction-free), as the robot's external-torque estimate uses."""
        self.data.qpos[:] = q
        self.data.qvel[:] = qd
        self.data.qacc[:] = qdd
        mujoco.mj_inverse(self.model, self.data)
        return self.data.qfrc_inverse.copy()

    def inertia_diagonal(self, q: Array) -> Array:
        self.data.qpos[:] = q
        mujoco.mj_forward(self.model, self.data)
        M = np.zeros((self.model.nv, self.model.nv))
        mujoco.mj_fullM(self.model, self.data, M)
        return np.diag(M) + self.armature


class TwinSensors:
    """What the robot reports of the twin's state: motor side, transmission torques."""

    def __init__(self, cfg: TwinConfig, n: int, rng: np.random.Generator) -> None:
        self.cfg = cfg
        self.rng = rng
        self.zero_offsets = np.deg2rad(rng.uniform(-cfg.joint_offset_deg, cfg.joint_offset_deg, n))
        self.torque_offsets = rng.normal(0.0, cfg.torque_offset, n)
        self.ripple_phase = rng.uniform(0.0, 2.0 * np.pi, n)

    def joint_positions(self, theta: Array) -> Array:
        q = theta + self.zero_offsets
        if self.cfg.encoder_noise:
            q = q + self.rng.normal(0.0, self.cfg.encoder_noise, q.size)
        if self.cfg.encoder_resolution:
            q = np.round(q / self.cfg.encoder_resolution) * self.cfg.encoder_resolution
        return q

    def joint_torques(self, transmission: Array) -> Array:
        noise = self.rng.normal(0.0, self.cfg.torque_noise, transmission.size)
        return transmission + self.torque_offsets + noise

    def ripple(self, q: Array) -> Array:
        """Periodic error of the external-torque estimate (the transmission's ripple, the
        model's errors): a few cycles per joint revolution."""
        return self.cfg.torque_ripple * np.sin(4.0 * q + self.ripple_phase)


class FlangeSensorModel:
    """The flange F/T sensor's errors: a gain error per axis, a bias that drifts linearly in a
    direction drawn per seed, noise shaped by the sensor's first-order filter, and a latency
    of whole control periods."""

    def __init__(self, cfg: TwinConfig, period: float, rng: np.random.Generator) -> None:
        self.cfg = cfg
        self.rng = rng
        self.gain = 1.0 + rng.uniform(-cfg.ft_gain_error, cfg.ft_gain_error, 6)
        direction = rng.normal(size=(2, 3))
        direction /= np.linalg.norm(direction, axis=1, keepdims=True)
        self.drift_per_s = np.concatenate(
            [direction[0] * cfg.ft_force_drift, direction[1] * cfg.ft_torque_drift]
        ) / 60.0
        self.alpha = 1.0 - np.exp(-2.0 * np.pi * cfg.ft_noise_cutoff_hz * period)
        # White noise through the filter: std of the output = std_in * sqrt(alpha / (2 - alpha)).
        std = np.repeat([cfg.ft_force_noise, cfg.ft_torque_noise], 3)
        self.white = std / np.sqrt(self.alpha / (2.0 - self.alpha))
        self.noise = rng.normal(0.0, 1.0, 6) * std
        self.history: list[tuple[float, Array]] = []

    def record(self, time: float, wrench: Array) -> None:
        """The physics' wrench at the end of a control period (tool on sensor)."""
        self.noise += self.alpha * (self.rng.normal(0.0, 1.0, 6) * self.white - self.noise)
        reading = self.gain * wrench + self.drift_per_s * time + self.noise
        self.history.append((time, reading))
        del self.history[: -(self.cfg.ft_latency_cycles + 1)]

    def newest(self) -> tuple[float, Array]:
        """The sample the sensor has delivered: ``ft_latency_cycles`` periods old."""
        return self.history[0]


class TwinArm:
    """The two-mass arm in MuJoCo, its position loop and its sensors.

    Args:
        model: the twin's MjModel (from :func:`two_mass_mjcf`, with the tool written in).
        joints: the arm's joint names.
        cfg: the parameters.
        robot_model: the robot's own gravity model.
        stiffness: the true transmission stiffness per joint [N·m/rad].
        period: the control period [s]; substeps: physics steps per period.
        rng: the twin's random numbers (sensors).
    """

    def __init__(self, model: mujoco.MjModel, joints: tuple[str, ...], cfg: TwinConfig,
                 robot_model: RobotGravityModel, stiffness: Array, period: float, substeps: int,
                 rng: np.random.Generator) -> None:
        self.model = model
        self.data = mujoco.MjData(model)
        self.cfg = cfg
        self.n = len(joints)
        self.ix = indices(model, joints)
        # The same indices as slices for the per-step code (views instead of gathers).
        self._motor_q, self._motor_v = as_slice(self.ix.motor_qpos), as_slice(self.ix.motor_dof)
        self._link_q, self._link_v = as_slice(self.ix.link_qpos), as_slice(self.ix.link_dof)
        self.robot_model = robot_model
        self.stiffness = stiffness
        self.period = period
        self.substeps = substeps
        self.sensors = TwinSensors(cfg, self.n, rng)
        self.ft = FlangeSensorModel(cfg, period, rng)
        self.tcp_site = mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_SITE, "tcp")
        self._fractions: dict[int, Array] = {}  # substep -> i / substeps, as a column
        self._derivative_alpha = 1.0 - np.exp(-2.0 * np.pi * DERIVATIVE_CUTOFF_HZ * period)
        self._bind_step()

    def _bind_step(self) -> None:
        """What :meth:`_physics_step` uses at every physics step, looked up once: views of the
        state's motor and link sides and of the applied forces, the gravity model's state and
        scratch buffers. The per-call cost of small numpy operations is most of a step's; the
        arithmetic stays the old one, element by element (tests/test_sim_speed_equivalence)."""
        d, n = self.data, self.n
        slices = all(isinstance(s, slice) for s in (self._motor_q, self._motor_v,
                                                     self._link_q, self._link_v))
        static = self.robot_model._static
        self._fast = slices and static.qpos.shape == (n,)
        if not self._fast:
            return
        self._qpos_motor = d.qpos[self._motor_q]
        self._qpos_link = d.qpos[self._link_q]
        self._applied_motor = d.qfrc_applied[self._motor_v]
        self._applied_link = d.qfrc_applied[self._link_v]
        # Every degree of freedom is a motor or a link side: each step overwrites all of the
        # applied forces and the zeroing before is not needed.
        covered = set(self.ix.motor_dof.tolist()) | set(self.ix.link_dof.tolist())
        self._covers = covered == set(range(self.model.nv))
        self._g_model, self._g_data, self._g_bias = (
            self.robot_model.model, static, self.robot_model._bias)
        self._g_qpos = static.qpos
        self._sd = np.empty(n)  # stiffness * delta
        self._soft = np.empty(n)
        self._offsets = self.sensors.zero_offsets
        self._softening = float(self.cfg.softening)
        self._softening_torque = float(self.cfg.softening_torque)

    # -- state ---------------------------------------------------------------------------------
    @property
    def theta(self) -> Array:
        return self.data.qpos[self._motor_q].copy()

    @property
    def link(self) -> Array:
        """Link-side joint angles (the secret): motor side plus transmission deflection."""
        return self.theta + self.data.qpos[self.ix.link_qpos]

    def transmission_torque(self) -> Array:
        """What the torque sensors see: the elastic element's torque, load on the link side."""
        delta = self.data.qpos[self._link_q]
        ddelta = self.data.qvel[self._link_v]
        if not self._fast:
            return self.stiffness * delta * self._softness(delta) + (
                self.cfg.transmission_damping * ddelta)
        # (stiffness * delta) * _softness(delta) + damping * ddelta in fewer numpy calls, the
        # same operations in the same order (see _physics_step).
        sd = self.stiffness * delta
        soft = sd / self._softening_torque
        np.multiply(soft, soft, out=soft)
        np.negative(soft, out=soft)
        np.exp(soft, out=soft)
        np.multiply(self._softening, soft, out=soft)
        np.subtract(1.0, soft, out=soft)
        np.multiply(sd, soft, out=sd)
        sd += self.cfg.transmission_damping * ddelta
        return sd

    def _softness(self, delta: Array) -> Array:
        torque = np.abs(self.stiffness * delta)
        return 1.0 - self.cfg.softening * np.exp(-((torque / self.cfg.softening_torque) ** 2))

    # -- start ---------------------------------------------------------------------------------
    def start(self, q0: Array, settle_time: float) -> None:
        """Place the motors at ``q0`` (reported zero offsets included), tune the servo at this
        pose from the robot's model, and let the arm settle under its weight."""
        theta0 = q0 - self.sensors.zero_offsets
        self.data.qpos[self.ix.motor_qpos] = theta0
        self.data.qpos[self.ix.link_qpos] = 0.0
        mujoco.mj_forward(self.model, self.data)
        # A first guess of the static deflection: the true load over the stiffness.
        load = self.data.qfrc_bias[self.ix.link_dof]
        self.data.qpos[self.ix.link_qpos] = load / self.stiffness
        inertia = self.robot_model.inertia_diagonal(q0)
        omega = 2.0 * np.pi * self.cfg.servo_bandwidth_hz
        self.kp = inertia * omega**2
        self.kv = 2.0 * self.cfg.servo_damping_ratio * inertia * omega
        self.model.actuator_gainprm[:, 0] = self.kp
        self.model.actuator_biasprm[:, 1] = -self.kp
        self.model.actuator_biasprm[:, 2] = -self.kv
        self.queue = [q0.copy() for _ in range(self.cfg.delay_cycles)]
        self.ctrl_from = theta0.copy()
        self.ctrl_to = theta0.copy()
        self.data.ctrl[:] = theta0
        # Settle as a robot that has been standing: the transmissions heavily damped first, so
        # the start does not ring (a real arm is at rest when guiding starts), then as they are.
        damping = self.model.dof_damping[self.ix.link_dof].copy()
        self.model.dof_damping[self.ix.link_dof] = 100.0 * np.maximum(damping, 1.0)
        steps = int(round(settle_time / self.model.opt.timestep))
        for _ in range(steps):
            self._physics_step(theta0)
        self.model.dof_damping[self.ix.link_dof] = damping
        for _ in range(steps // 2):
            self._physics_step(theta0)
        if self.cfg.fixture:
            self.clamp()
            for _ in range(steps // 2):
                self._physics_step(theta0)
        self.data.time = 0.0
        mujoco.mj_forward(self.model, self.data)
        self._reported = self.sensors.joint_positions(self.theta)

    def clamp(self) -> None:
        """Clamp the tool where it is: the fixture placed at the tool body, the weld active."""
        tool = mujoco.mj_name2id(self.model, mujoco.mjtObj.mjOBJ_BODY, "tool")
        fixture = mujoco.mj_name2id(self.model, mujoco.mjtObj.mjOBJ_BODY, "fixture")
        weld = mujoco.mj_name2id(self.model, mujoco.mjtObj.mjOBJ_EQUALITY, "fixture")
        if min(tool, fixture, weld) < 0:
            raise ValueError("the twin was built without a fixture (twin.fixture = false)")
        mocap = self.model.body_mocapid[fixture]
        self.data.mocap_pos[mocap] = self.data.xpos[tool]
        self.data.mocap_quat[mocap] = self.data.xquat[tool]
        self.data.eq_active[weld] = 1

    # -- the position loop ----------------------------------------------------------------------
    def command(self, q: Array) -> None:
        """A joint command from the controller (in its reported joint frame)."""
        self.queue.append(np.asarray(q, dtype=float).copy())

    def advance(self) -> None:
        """One control period: the delayed command, interpolated, tracked by the servo."""
        target = self.queue.pop(0)  # the command of delay_cycles periods ago
        self.ctrl_from = self.ctrl_to
        self.ctrl_to = target - self.sensors.zero_offsets
        n = self.substeps
        if n not in self._fractions:
            self._fractions[n] = (np.arange(1, n + 1) / n)[:, None]
        # Every substep's set-point at once: the same arithmetic, element by element, as
        # ctrl_from + (ctrl_to - ctrl_from) * (i / n) for i = 1 ... n.
        setpoints = self.ctrl_from + (self.ctrl_to - self.ctrl_from) * self._fractions[n]
        for setpoint in setpoints:
            self._physics_step(setpoint)

    def _physics_step(self, setpoint: Array) -> None:
        if not self._fast:
            self._physics_step_general(setpoint)
            return
        d = self.data
        d.ctrl[:] = setpoint
        # The robot's gravity feed-forward (RobotGravityModel.torque, its steps inline), at the
        # measured motor angles written straight into the model's state.
        np.add(self._qpos_motor, self._offsets, out=self._g_qpos)
        g_model, g_data = self._g_model, self._g_data
        _mj_kinematics(g_model, g_data)
        _mj_compos(g_model, g_data)
        _mj_rne(g_model, g_data, 0, self._g_bias)
        if not self._covers:
            d.qfrc_applied[:] = 0.0
        self._applied_motor[:] = self._g_bias
        link = self._applied_link
        if self._softening:
            # stiffness * delta * (1 - softness(delta)), softness as _softness computes it:
            # 1 - softening * exp(-((|stiffness * delta| / softening_torque) ** 2)); the
            # square of |x| / c is the square of x / c, bit for bit.
            sd, soft = self._sd, self._soft
            np.multiply(self.stiffness, self._qpos_link, out=sd)
            np.divide(sd, self._softening_torque, out=soft)
            np.multiply(soft, soft, out=soft)
            np.negative(soft, out=soft)
            np.exp(soft, out=soft)
            np.multiply(self._softening, soft, out=soft)
            np.subtract(1.0, soft, out=soft)
            np.subtract(1.0, soft, out=soft)
            np.multiply(sd, soft, out=soft)
            np.add(soft, 0.0, out=link)  # 0 + lost, as the old `applied[link] += lost`
        else:
            link[:] = 0.0
        _mj_step(self.model, d)

    def _physics_step_general(self, setpoint: Array) -> None:
        d = self.data
        d.ctrl[:] = setpoint
        # The robot's gravity feed-forward, from its own model at its measured motor angles.
        measured = d.qpos[self._motor_q] + self.sensors.zero_offsets
        applied = d.qfrc_applied
        applied[:] = 0.0
        applied[self._motor_v] = self.robot_model.torque(measured)
        if self.cfg.softening:
            # The linear spring is MuJoCo's; the softening near zero torque is added here.
            delta = d.qpos[self._link_q]
            lost = self.stiffness * delta * (1.0 - self._softness(delta))
            applied[self._link_v] += lost
        mujoco.mj_step(self.model, d)

    # -- what the robot reports -----------------------------------------------------------------
    def _derivatives(self, q: Array) -> tuple[Array, Array]:
        """Joint speed and acceleration from the measured positions, each low-passed at
        ``DERIVATIVE_CUTOFF_HZ`` (the encoder's quantization differentiated is noise)."""
        if not hasattr(self, "_q_prev"):
            self._q_prev, self._qd, self._qdd = q.copy(), np.zeros_like(q), np.zeros_like(q)
        alpha = self._derivative_alpha
        qd = self._qd + alpha * ((q - self._q_prev) / self.period - self._qd)
        self._qdd += alpha * ((qd - self._qd) / self.period - self._qdd)
        self._q_prev, self._qd = q.copy(), qd
        return self._qd.copy(), self._qdd.copy()

    def state(self, time: float, events: tuple[str, ...], hand: Array | None) -> RobotState:
        # The motor angles as a view when they are one (joint_positions makes a new array).
        q = self.sensors.joint_positions(self._qpos_motor if self._fast else self.theta)
        tau = self.sensors.joint_torques(self.transmission_torque())
        # The robot's own rigid-body model, at its measured joints and their filtered
        # derivatives: what the arm's weight and motion exert on the joints. What is left of
        # the measured torque is "external" (sign: load on the joint, as RobotState says).
        qd, qdd = self._derivatives(q)
        tau_model = -self.robot_model.inverse_dynamics(q, qd, qdd)
        tau_ext = tau - tau_model + self.sensors.ripple(q)
        p = self.data.site_xpos[self.tcp_site].copy()
        R = self.data.site_xmat[self.tcp_site].reshape(3, 3)
        return RobotState(
            time=time, q=q, tau_measured=tau, tau_external=tau_ext, events=events,
            q_commanded=self.ctrl_to + self.sensors.zero_offsets,
            truth=Truth(p, matrix_to_quat_wxyz(R), hand),
        )
