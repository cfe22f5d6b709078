"""The control tick of :mod:`hgcli.core.controller` fused into loops over flat arrays.

The same law, stage for stage, written in the subset of Python that numba compiles: plain
loops over float64 arrays, no objects. :func:`step_kernel` is :func:`controller.step` with its
inputs and outputs packed into flat arrays (:func:`pack_params`, :func:`pack_state`,
:func:`unpack`); :func:`step_flange_kernel` also does the command kinematics' tool offset (the
TCP pose and Jacobian from the flange's), and :func:`snapshot_kernel` the same for a whole
:class:`KinematicsSnapshot`. The numpy functions of ``controller`` stay the specification: a
property test compares the two on random inputs (``tests/test_fused.py``).

Nothing here imports a compiler: ``hgcli.compiled`` compiles these functions (and runs them,
uncompiled, when asked), so this module is as pure as the rest of the core.

The damped pseudo-inverse of eq. (21) is computed by one-sided Jacobi rotations (Hestenes) on
J^T: A W = B with B's columns orthogonal, sigma_i = |b_i|, U = W, V = B diag(1/sigma), so that
q_dot = sum_i b_i (w_i . x_dot) / (sigma_i^2 + lambda^2) and I - J^+ J = I - sum_i v_i v_i^T,
the same quantities as the SVD of ``ik.damped_pseudo_inverse`` (to rounding).
"""

from __future__ import annotations

import math
from fractions import Fraction

import numpy as np
from numpy.typing import NDArray

from hgcli.core import groups
from hgcli.core.control_params import ControlParams, Mode
from hgcli.core.controller import LATCH_FRACTION, ControlState, StepResult
from hgcli.core.snapshot import KinematicsSnapshot
from hgcli.core.spatial import Twist, Wrench

Array = NDArray[np.float64]

# -- parameter layout: P[...] ---------------------------------------------------------------
P_N = 0  # number of joints
P_DT = 1
P_MASS = 2
P_COM = 3  # 3
P_FBIAS = 6  # 3
P_TBIAS = 9  # 3
P_GRAV = 12  # 3
P_GRIP = 15  # 3
P_MODE = 18  # 0 precision, 1 exclusive, 2 free
P_HYST = 19
P_DWELL = 20  # switch dwell in ticks, int(round(switch_dwell / dt))
P_LOCK = 21  # 0 every axis free in the base frame, 1 base frame, 2 tool frame, 3 user frame
P_MASK = 22  # 6
P_RUSER = 28  # 9, row-major
P_FR = 37
P_B = 38
P_TAUR = 39
P_BETA = 40
P_GRIPU = 41
P_VMAX = 42
P_WMAX = 43
P_AMAXL = 44
P_AMAXA = 45
P_KP = 46
P_KR = 47
P_SIGT = 48
P_MAXDAMP = 49
P_SIGSLOW = 50
P_SIGSTOP = 51
P_NSGAIN = 52
P_SOFT = 53
P_HARD = 54
P_FF = 55  # 1: deflection feed-forward on
P_FFCUT = 56
P_FFREST = 57
P_FBCMD = 58  # 1: the hold feedback is the command's pose (step_flange_kernel)
P_LAG = 59  # 1: servo-lag feed-forward on, eq. (S4)
P_LAGV = 60  # its smoothing speed [rad/s]
P_RINERT = 61  # the rotation's inertia i of eq. (13) [kg·m²], 0: eq. (19) as is
P_FFHAND = 62  # the hand force f_0 of eq. (F1) [N], 0: the low-passed wrench always
P_JOINTS = 63  # then q_min, q_max, qdot_max, joint_stiffness, lag coulomb, lag velocity: n each

# -- state layout: S[...] (ControlState), n-sized blocks after the fixed part ---------------
S_PREF = 0  # 3
S_RREF = 3  # 9, row-major
S_TWIST = 12  # 6
S_AXIS = 18
S_ROT = 19
S_HASFF = 20
S_FF = 21  # 6
S_HASREST = 27
S_PEND = 28  # rival axis, count
S_PENDROT = 30  # rival group, count
S_SIGMA = 32
S_HASSENT = 33
S_FIXED = 34  # then q_cmd, q_rest, q_sent: n each

# -- results after the new state: O[state_size(n) + ...] -------------------------------------
R_HAND = 0  # 6: compensated wrench, moment about the sensor origin
R_FORCE = 6  # 3
R_MOMENT = 9  # 3
R_TWIST = 12  # 6
R_SIGMA = 18
R_DAMPING = 19
R_SCALE = 20
R_ROTATING = 21  # 1.0 when the rotation group moves this tick (the result's group), else 0.0
R_SIZE = 22

# -- kinematics layout of snapshot_kernel: p_tcp, R_tcp, p_sensor, R_sensor, J (6 x n) -----
K_PTCP = 0
K_RTCP = 3
K_PS = 12
K_RS = 15
K_J = 24

_MODES = {Mode.PRECISION: 0.0, Mode.EXCLUSIVE: 1.0, Mode.FREE: 2.0}

__all__ = [
    "ENTRY_POINTS",
    "KERNELS",
    "FusedStep",
    "joint_torque_kernel",
    "compiles",
    "pack_kinematics",
    "pack_params",
    "pack_state",
    "params_size",
    "snapshot_kernel",
    "state_size",
    "step_flange_kernel",
    "step_kernel",
    "step_measured_kernel",
    "measured_kernel",
    "tick_kernel",
    "unpack",
    "unpack_sizes",
]


def params_size(n: int) -> int:
    return P_JOINTS + 6 * n


def state_size(n: int) -> int:
    return S_FIXED + 3 * n


def unpack_sizes(n: int) -> tuple[int, int]:
    """The length of the output of the step kernels and where the results start in it."""
    return state_size(n) + R_SIZE, state_size(n)


def compiles(params: ControlParams) -> bool:
    """Whether the kernels cover ``params`` (else the caller runs ``controller.step``).

    Eq. (21) by Jacobi rotations needs at least as many joints as task axes (n >= 6).
    """
    return params.ik.q_min.size >= 6


def pack_params(params: ControlParams, feedback_commanded: bool = False) -> Array:
    """``params`` as the flat array the kernels read (layout ``P_*``)."""
    n = params.ik.q_min.size
    P = np.zeros(params_size(n))
    adm, ik, grp, tool = params.admittance, params.ik, params.groups, params.tool
    lock = grp.axis_lock
    P[P_N] = n
    P[P_DT] = params.dt
    P[P_MASS] = tool.mass
    P[P_COM : P_COM + 3] = tool.com_in_sensor
    P[P_FBIAS : P_FBIAS + 3] = tool.force_bias
    P[P_TBIAS : P_TBIAS + 3] = tool.torque_bias
    P[P_GRAV : P_GRAV + 3] = tool.gravity_in_base
    P[P_GRIP : P_GRIP + 3] = params.grip_in_sensor
    P[P_MODE] = _MODES[grp.mode]
    P[P_HYST] = grp.hysteresis
    P[P_DWELL] = int(round(grp.switch_dwell / params.dt))
    if lock.R_base_user is not None:
        P[P_LOCK] = 3
        P[P_RUSER : P_RUSER + 9] = np.asarray(lock.R_base_user, dtype=float).ravel()
    elif not np.asarray(lock.mask).all():
        P[P_LOCK] = 2 if lock.in_tool else 1
    P[P_MASK : P_MASK + 6] = lock.mask
    P[P_FR] = adm.translation.threshold
    P[P_B] = adm.translation.damping
    P[P_TAUR] = adm.rotation.threshold
    P[P_BETA] = adm.rotation.damping
    P[P_GRIPU] = adm.grip_uncertainty
    P[P_VMAX] = adm.max_tcp_speed
    P[P_WMAX] = adm.max_tcp_angular_speed
    P[P_AMAXL] = adm.max_linear_acceleration
    P[P_AMAXA] = adm.max_angular_acceleration
    P[P_RINERT] = adm.rotation_inertia
    P[P_KP] = params.hold.gain_linear
    P[P_KR] = params.hold.gain_angular
    P[P_SIGT] = ik.sigma_threshold
    P[P_MAXDAMP] = ik.max_damping
    P[P_SIGSLOW] = ik.sigma_slow
    P[P_SIGSTOP] = ik.sigma_stop
    P[P_NSGAIN] = ik.nullspace_gain
    P[P_SOFT] = ik.soft_margin
    P[P_HARD] = ik.hard_margin
    j = P_JOINTS
    P[j : j + n] = ik.q_min
    P[j + n : j + 2 * n] = ik.q_max
    P[j + 2 * n : j + 3 * n] = ik.qdot_max
    if params.feedforward is not None:
        P[P_FF] = 1.0
        P[P_FFCUT] = params.feedforward.cutoff_hz
        P[P_FFREST] = params.feedforward.rest_cutoff_hz
        P[P_FFHAND] = params.feedforward.hand_force
        P[j + 3 * n : j + 4 * n] = params.feedforward.joint_stiffness
    if params.servo_lag is not None:
        P[P_LAG] = 1.0
        P[P_LAGV] = params.servo_lag.smoothing
        P[j + 4 * n : j + 5 * n] = params.servo_lag.coulomb
        P[j + 5 * n : j + 6 * n] = params.servo_lag.velocity
    P[P_FBCMD] = 1.0 if feedback_commanded else 0.0
    return P


def pack_state(state: object, n: int) -> Array:
    """A :class:`controller.ControlState` as the flat array the kernels read (layout ``S_*``)."""
    S = np.zeros(state_size(n))
    S[S_PREF : S_PREF + 3] = state.p_ref  # type: ignore[attr-defined]
    S[S_RREF : S_RREF + 9] = np.asarray(state.R_ref).ravel()  # type: ignore[attr-defined]
    S[S_TWIST : S_TWIST + 6] = state.twist  # type: ignore[attr-defined]
    S[S_AXIS] = state.axis  # type: ignore[attr-defined]
    S[S_ROT] = int(state.rotation)  # type: ignore[attr-defined]
    ff = state.ff_wrench  # type: ignore[attr-defined]
    if ff is not None:
        S[S_HASFF] = 1.0
        S[S_FF : S_FF + 6] = ff
    rest = state.q_rest  # type: ignore[attr-defined]
    if rest is not None:
        S[S_HASREST] = 1.0
        S[S_FIXED + n : S_FIXED + 2 * n] = rest
    S[S_PEND : S_PEND + 2] = state.pending  # type: ignore[attr-defined]
    S[S_PENDROT : S_PENDROT + 2] = state.pending_rotation  # type: ignore[attr-defined]
    S[S_SIGMA] = state.sigma  # type: ignore[attr-defined]
    S[S_FIXED : S_FIXED + n] = state.q_cmd  # type: ignore[attr-defined]
    sent = state.q_sent  # type: ignore[attr-defined]
    if sent is not None:
        S[S_HASSENT] = 1.0
        S[S_FIXED + 2 * n : S_FIXED + 3 * n] = sent
    return S


def pack_kinematics(kin: KinematicsSnapshot) -> Array:
    """A :class:`KinematicsSnapshot`'s arrays as the flat array the kernels read (layout
    ``K_*``: what :func:`measured_kernel` writes), for a snapshot made elsewhere."""
    n = np.shape(kin.J_base_tcp)[1]
    K = np.empty(K_J + 6 * n)
    K[K_PTCP : K_PTCP + 3] = kin.p_base_tcp
    K[K_RTCP : K_RTCP + 9] = np.ravel(kin.R_base_tcp)
    K[K_PS : K_PS + 3] = kin.p_base_sensor
    K[K_RS : K_RS + 9] = np.ravel(kin.R_base_sensor)
    K[K_J:] = np.ravel(kin.J_base_tcp)
    return K


_ROTATIONS = (groups.Rotation.NONE, groups.Rotation.TILT, groups.Rotation.SPIN)


def unpack(out: Array, n: int, previous: ControlState) -> StepResult:
    """The :class:`StepResult` of a step kernel's output (its arrays are views of ``out``).

    Built for the tick (this is most of the compiled step's Python): the scalars read in one
    ``tolist``, the frozen :class:`ControlState` filled without its ``__init__`` (which sets
    each of its 12 fields through ``object.__setattr__``), the named tuples by
    ``tuple.__new__``: the same objects, field for field, as the plain constructors give."""
    r = S_FIXED + 3 * n
    q_command = out[S_FIXED + 2 * n : r]
    x = out.tolist()  # the scalars, read once (an element of an array costs as much as this)
    axis = int(x[S_AXIS])
    latched = _ROTATIONS[int(x[S_ROT])]
    state = _new_state(
        q_cmd=out[S_FIXED : S_FIXED + n],
        p_ref=out[S_PREF : S_PREF + 3],
        R_ref=out[S_RREF : S_RREF + 9].reshape(3, 3),
        twist=out[S_TWIST : S_TWIST + 6],
        axis=axis,
        rotation=latched,
        ff_wrench=out[S_FF : S_FF + 6] if x[S_HASFF] else None,
        q_rest=previous.q_rest,
        pending=(int(x[S_PEND]), int(x[S_PEND + 1])),
        pending_rotation=(int(x[S_PENDROT]), int(x[S_PENDROT + 1])),
        sigma=x[S_SIGMA],
        q_sent=q_command,
    )
    return _tuple_new(StepResult, (
        state,
        q_command,
        _tuple_new(Wrench, (out[r + R_HAND : r + R_HAND + 3], out[r + R_HAND + 3 : r + 6])),
        out[r + R_FORCE : r + R_FORCE + 3],
        out[r + R_MOMENT : r + R_MOMENT + 3],
        _tuple_new(Twist, (out[r + R_TWIST : r + R_TWIST + 3],
                           out[r + R_TWIST + 3 : r + R_TWIST + 6])),
        axis,
        latched if x[r + R_ROTATING] else groups.Rotation.NONE,
        x[r + R_SIGMA],
        x[r + R_DAMPING],
        x[r + R_SCALE],
    ))  # fmt: skip


_tuple_new = tuple.__new__


def _new_state(**fields: object) -> ControlState:
    """A :class:`ControlState` of exactly ``fields`` (all of them), past the frozen
    dataclass's ``__init__``: the object its constructor would build."""
    state = object.__new__(ControlState)
    state.__dict__.update(fields)
    return state


class FusedStep:
    """:func:`controller.step` (same arguments, same result) computed by the step kernels.

    Args:
        kernels: an object with ``step_kernel`` and ``step_flange_kernel``: the compiled ones
            (``hgcli.compiled``) or this module's own functions (plain Python, slow).

    The packed parameters are kept while the same ``params`` object is passed (the dataclasses
    are frozen; their arrays must not be changed in place), the packed state while the state
    passed is the one the previous call returned.
    """

    def __init__(self, kernels: object) -> None:
        self._kernels = kernels
        self._params: tuple[ControlParams, bool] | None = None
        self._P = np.zeros(0)
        self._n = 0
        self._state: ControlState | None = None
        self._S = np.zeros(0)
        self._W = np.empty(6)  # the raw wrench, read by the kernel within the call

    def _packed(
        self, state: ControlState, params: ControlParams, feedback_commanded: bool
    ) -> tuple[Array, Array, int]:
        cached = self._params
        if cached is None or cached[0] is not params or cached[1] != feedback_commanded:
            self._P = pack_params(params, feedback_commanded)
            self._n = params.ik.q_min.size
            self._params = (params, feedback_commanded)
            self._state = None
        n = self._n
        S = self._S if state is self._state else pack_state(state, n)
        return self._P, S, n

    def _finish(self, out: Array, n: int, state: ControlState) -> StepResult:
        result = unpack(out, n, state)
        self._state, self._S = result.state, out  # out begins with the state's layout
        return result

    def __call__(
        self,
        state: ControlState,
        wrench_in_sensor: Wrench,
        kin: KinematicsSnapshot,
        params: ControlParams,
        kin_feedback: KinematicsSnapshot | None = None,
        kin_command: KinematicsSnapshot | None = None,
    ) -> StepResult:
        P, S, n = self._packed(state, params, False)
        fb = kin if kin_feedback is None else kin_feedback
        kc = kin if kin_command is None else kin_command
        out = np.empty(S_FIXED + 3 * n + R_SIZE)
        args = (
            P, S, wrench_in_sensor.force, wrench_in_sensor.torque, kin.p_base_tcp,
            kin.R_base_tcp, kin.p_base_sensor, kin.R_base_sensor, kin.J_base_tcp,
            fb.p_base_tcp, fb.R_base_tcp, kc.J_base_tcp,
        )  # fmt: skip
        kernel = self._kernels.step_kernel  # type: ignore[attr-defined]
        try:
            kernel(*args, out)
        except TypeError:  # an integer or non-array input: the compiled kernel takes float64
            kernel(*(np.asarray(a, dtype=float) for a in args), out)
        return self._finish(out, n, state)

    def step_flange(
        self,
        state: ControlState,
        wrench_in_sensor: Wrench,
        kin: KinematicsSnapshot,
        params: ControlParams,
        T_base_flange: Array,
        J_flange: Array,
        T_flange_tcp: Array,
        feedback_commanded: bool = False,
    ) -> StepResult:
        """The step with the command's kinematics given by its flange pose (4 x 4) and
        Jacobian (6 x n, base frame, at the flange origin) and the tool's ``T_flange_tcp``; the
        hold feedback is the measured TCP or, with ``feedback_commanded``, the command's."""
        P, S, n = self._packed(state, params, feedback_commanded)
        out = np.empty(S_FIXED + 3 * n + R_SIZE)
        args = (
            P, S, wrench_in_sensor.force, wrench_in_sensor.torque, kin.p_base_tcp,
            kin.R_base_tcp, kin.p_base_sensor, kin.R_base_sensor, kin.J_base_tcp,
            T_base_flange, J_flange, T_flange_tcp,
        )  # fmt: skip
        kernel = self._kernels.step_flange_kernel  # type: ignore[attr-defined]
        try:
            kernel(*args, out)
        except TypeError:
            kernel(*(np.asarray(a, dtype=float) for a in args), out)
        return self._finish(out, n, state)

    def step_measured(
        self,
        state: ControlState,
        wrench_in_sensor: Wrench,
        K: Array,
        params: ControlParams,
        T_base_flange: Array,
        J_flange: Array,
        T_flange_tcp: Array,
        feedback_commanded: bool = False,
    ) -> StepResult:
        """:meth:`step_flange` with the measured kinematics given as :func:`measured_kernel`'s
        output ``K`` (the buffer of the snapshot's arrays): the same result, with the kernel
        (:func:`tick_kernel`) given no per-field arrays and called past the dispatcher's
        typing where the kernels offer that (``entry_point``: every argument is then a float64
        array made here, by Pinocchio, or by :func:`measured_kernel`/:func:`pack_kinematics`;
        ``T_flange_tcp`` must be one)."""
        P, S, n = self._packed(state, params, feedback_commanded)
        out = np.empty(S_FIXED + 3 * n + R_SIZE)
        W = self._W
        W[:3] = wrench_in_sensor.force  # also converts: the kernel reads float64
        W[3:] = wrench_in_sensor.torque
        self._tick(TICK_STEP, P, S, W, K, T_base_flange, J_flange, T_flange_tcp, T_flange_tcp,
                   out)  # fmt: skip
        return self._finish(out, n, state)

    @property
    def _tick(self) -> object:
        """:func:`tick_kernel`: its entry point where the kernels offer one, else itself."""
        kernel = self.__dict__.get("_tick_kernel")
        if kernel is None:
            entry = getattr(self._kernels, "entry_point", None)
            kernel = (
                entry("tick_kernel") if entry is not None
                else self._kernels.tick_kernel  # type: ignore[attr-defined]
            )  # fmt: skip
            self.__dict__["_tick_kernel"] = kernel
        return kernel


# -- small algebra (3-vectors, row-major 3 x 3 in flat arrays) --------------------------------


def _norm3(a: Array) -> float:
    return math.sqrt(a[0] * a[0] + a[1] * a[1] + a[2] * a[2])


def _matvec(R: Array, x: Array, out: Array) -> None:
    """out = R x, R 3 x 3."""
    for i in range(3):
        out[i] = R[i, 0] * x[0] + R[i, 1] * x[1] + R[i, 2] * x[2]


def _matTvec(R: Array, x: Array, out: Array) -> None:
    """out = R^T x, R 3 x 3."""
    for i in range(3):
        out[i] = R[0, i] * x[0] + R[1, i] * x[1] + R[2, i] * x[2]


def _cross(a: Array, b: Array, out: Array) -> None:
    out[0] = a[1] * b[2] - a[2] * b[1]
    out[1] = a[2] * b[0] - a[0] * b[2]
    out[2] = a[0] * b[1] - a[1] * b[0]


def _clamp_norm(v: Array, limit: float) -> None:
    """ik.clamp_norm in place."""
    n = _norm3(v)
    if not (n <= limit or n == 0.0):
        s = limit / n
        for i in range(3):
            v[i] = v[i] * s


def _deadband(command: Array, threshold: float, damping: float, out: Array) -> None:
    """admittance.deadband_velocity, eq. (18)-(19)."""
    n = _norm3(command)
    if n <= threshold or n == 0.0:
        out[0] = 0.0
        out[1] = 0.0
        out[2] = 0.0
        return
    s = (n - threshold) / (damping * n)
    for i in range(3):
        out[i] = command[i] * s


def _rate_limit(target: Array, previous: Array, max_step: float) -> None:
    """ik.rate_limit in place on ``target``."""
    d = np.empty(3)
    for i in range(3):
        d[i] = target[i] - previous[i]
    _clamp_norm(d, max_step)
    for i in range(3):
        target[i] = previous[i] + d[i]


def _log_so3(R: Array, out: Array) -> None:
    """spatial.log_so3."""
    c = (R[0, 0] + R[1, 1] + R[2, 2] - 1.0) / 2.0
    c = min(1.0, max(-1.0, c))
    theta = math.acos(c)
    w0 = R[2, 1] - R[1, 2]
    w1 = R[0, 2] - R[2, 0]
    w2 = R[1, 0] - R[0, 1]
    if theta < 1e-6:
        out[0] = 0.5 * w0
        out[1] = 0.5 * w1
        out[2] = 0.5 * w2
        return
    if math.pi - theta < 1e-4:
        axis = np.empty(3)
        for i in range(3):
            axis[i] = math.sqrt(max((R[i, i] + 1.0) / 2.0, 0.0))
        k = 0
        for i in range(1, 3):
            if axis[i] > axis[k]:
                k = i
        a = np.empty(3)
        for i in range(3):
            a[i] = ((R[k, i] + (1.0 if i == k else 0.0)) / 2.0) / axis[k]
        na = _norm3(a)
        for i in range(3):
            a[i] = a[i] / na
        if a[0] * w0 + a[1] * w1 + a[2] * w2 < 0:
            for i in range(3):
                a[i] = -a[i]
        for i in range(3):
            out[i] = theta * a[i]
        return
    s = theta / (2.0 * math.sin(theta))
    out[0] = s * w0
    out[1] = s * w1
    out[2] = s * w2


def _exp_so3(omega: Array, out: Array) -> None:
    """spatial.exp_so3 into the 3 x 3 ``out``."""
    theta = _norm3(omega)
    x, y, z = omega[0], omega[1], omega[2]
    K = np.zeros((3, 3))
    K[0, 1] = -z
    K[0, 2] = y
    K[1, 0] = z
    K[1, 2] = -x
    K[2, 0] = -y
    K[2, 1] = x
    if theta < 1e-9:
        a = 1.0
        b = 0.5
    else:
        a = math.sin(theta) / theta
        b = (1.0 - math.cos(theta)) / theta**2
    for i in range(3):
        for j in range(3):
            kk = K[i, 0] * K[0, j] + K[i, 1] * K[1, j] + K[i, 2] * K[2, j]
            out[i, j] = (1.0 if i == j else 0.0) + a * K[i, j] + b * kk


def _latch(
    candidate: int, current: int, none: int, rival: int, count: int, dwell: int
) -> tuple[int, int, int]:
    """controller._latch: (choice, rival, count)."""
    if candidate == current or current == none or candidate == none or dwell <= 1:
        return candidate, none, 0
    count = count + 1 if rival == candidate else 1
    if count >= dwell:
        return candidate, none, 0
    return current, candidate, count


# -- eq. (21): damped pseudo-inverse by one-sided Jacobi --------------------------------------


#: One-sided Jacobi's convergence test: a pair of columns is orthogonal when |gamma| <=
#: JACOBI_TOL sqrt(alpha beta), a few times the double's rounding (n eps, Demmel and Veselic
#: 1992). A tolerance below the rounding (1e-17 once) is never met at most poses: the sweeps
#: then ran to their cap of 60 (46 against 9 us a tick).
JACOBI_TOL = 6.0 * 2.220446049250313e-16


def _jacobi(J: Array, B: Array, W: Array, sig: Array) -> None:
    """One-sided Jacobi on A = J^T (n x 6): B = A W with orthogonal columns, sig their norms."""
    n = J.shape[1]
    for i in range(n):
        for c in range(6):
            B[i, c] = J[c, i]
    for i in range(6):
        for c in range(6):
            W[i, c] = 1.0 if i == c else 0.0
    for _sweep in range(60):
        rotated = False
        for p in range(5):
            for q in range(p + 1, 6):
                alpha = 0.0
                beta = 0.0
                gamma = 0.0
                for i in range(n):
                    alpha += B[i, p] * B[i, p]
                    beta += B[i, q] * B[i, q]
                    gamma += B[i, p] * B[i, q]
                if gamma == 0.0 or abs(gamma) <= JACOBI_TOL * math.sqrt(alpha * beta):
                    continue
                rotated = True
                zeta = (beta - alpha) / (2.0 * gamma)
                t = (1.0 if zeta >= 0.0 else -1.0) / (abs(zeta) + math.sqrt(1.0 + zeta * zeta))
                c = 1.0 / math.sqrt(1.0 + t * t)
                s = c * t
                for i in range(n):
                    bp = B[i, p]
                    bq = B[i, q]
                    B[i, p] = c * bp - s * bq
                    B[i, q] = s * bp + c * bq
                for i in range(6):
                    wp = W[i, p]
                    wq = W[i, q]
                    W[i, p] = c * wp - s * wq
                    W[i, q] = s * wp + c * wq
        if not rotated:
            break
    for c in range(6):
        acc = 0.0
        for i in range(n):
            acc += B[i, c] * B[i, c]
        sig[c] = math.sqrt(acc)


def _joint_motion(
    P: Array, J: Array, twist: Array, q_prev: Array, q_rest: Array, has_rest: bool,
    sigma_prev: float, qdot: Array,
) -> tuple[float, float, float]:  # fmt: skip
    """controller.joint_motion: qdot (scaled, in place) and (scale, sigma_min, damping)."""
    n = J.shape[1]
    B = np.empty((n, 6))
    W = np.empty((6, 6))
    sig = np.empty(6)
    _jacobi(J, B, W, sig)
    sigma_min = sig[0]
    for c in range(1, 6):
        if sig[c] < sigma_min:
            sigma_min = sig[c]
    # ik.adaptive_damping
    sig_t = P[P_SIGT]
    if sigma_min >= sig_t or sig_t <= 0.0:
        lam = 0.0
    else:
        lam = P[P_MAXDAMP] * math.sqrt(1.0 - (sigma_min / sig_t) ** 2)
    for i in range(n):
        qdot[i] = 0.0
    for c in range(6):
        ux = 0.0
        for r in range(6):
            ux += W[r, c] * twist[r]
        g = ux / (sig[c] * sig[c] + lam * lam)
        for i in range(n):
            qdot[i] += B[i, c] * g
    j = P_JOINTS
    soft = P[P_SOFT]
    gain = P[P_NSGAIN]
    if gain > 0.0 and has_rest:
        # ik.nullspace_velocity: (I - V V^T) (pull + 4 gain push)
        task = np.empty(n)
        near = False
        for i in range(n):
            task[i] = gain * (q_rest[i] - q_prev[i])
            if P[j + n + i] - q_prev[i] < soft or q_prev[i] - P[j + i] < soft:
                near = True
        if near:
            for i in range(n):
                to_max = P[j + n + i] - q_prev[i]
                to_min = q_prev[i] - P[j + i]
                push = -(soft - to_max) if to_max < soft else 0.0
                push = push + (soft - to_min if to_min < soft else 0.0)
                task[i] = task[i] + 4.0 * gain * push
        proj = np.empty(n)
        for i in range(n):
            proj[i] = task[i]
        for c in range(6):
            s2 = sig[c] * sig[c]
            vt = 0.0
            for i in range(n):
                vt += B[i, c] * task[i]
            for i in range(n):
                proj[i] -= B[i, c] * vt / s2
        for i in range(n):
            qdot[i] += proj[i]
    # ik.speed_scale
    peak = 0.0
    for i in range(n):
        r = abs(qdot[i]) / P[j + 2 * n + i]
        if r > peak or i == 0:
            peak = r
    scale = 1.0 if peak <= 1.0 else 1.0 / peak
    # ik.limit_margin_scale
    span = max(soft - P[P_HARD], 1e-9)
    found = False
    dmin = 0.0
    for i in range(n):
        if abs(qdot[i]) > 1e-12:
            d = P[j + n + i] - q_prev[i] if qdot[i] > 0.0 else q_prev[i] - P[j + i]
            if not found or d < dmin:
                dmin = d
                found = True
    if found:
        margin = min(1.0, max(0.0, (dmin - P[P_HARD]) / span))
        scale = min(scale, margin)
    # ik.singularity_scale
    slow, stop = P[P_SIGSLOW], P[P_SIGSTOP]
    if not (sigma_min >= sigma_prev or sigma_min >= slow):
        scale = min(scale, min(1.0, max(0.0, (sigma_min - stop) / max(slow - stop, 1e-12))))
    for i in range(n):
        qdot[i] = qdot[i] * scale
    return scale, sigma_min, lam


# -- the tick ----------------------------------------------------------------------------------


def _select(
    P: Array, S: Array, force_base: Array, moment_sensor: Array, R_s: Array, R_tcp: Array,
    tau_r: float, trans: Array, rot: Array, out: Array,
) -> tuple[int, int]:  # fmt: skip
    """controller.select_motion: the commands into ``trans`` and ``rot`` (base frame), the
    latching state into ``out``'s state part; returns (axis, rotation group)."""
    mode = int(P[P_MODE])
    if mode == 2:
        for i in range(3):
            trans[i] = force_base[i]
        _matvec(R_s, moment_sensor, rot)
        out[S_PEND] = -1.0
        out[S_PEND + 1] = 0.0
        out[S_PENDROT] = 0.0
        out[S_PENDROT + 1] = 0.0
        return -1, 0
    hyst = P[P_HYST]
    dwell = int(P[P_DWELL])
    prev_axis = int(S[S_AXIS])
    prev_rot = int(S[S_ROT])
    # groups.select_translation, eq. (4)
    ax, ay, az = abs(force_base[0]), abs(force_base[1]), abs(force_base[2])
    if ax > ay and ax > az:
        axis = 0
    elif ay > ax and ay > az:
        axis = 1
    elif az > ax and az > ay:
        axis = 2
    else:
        axis = -1
    if hyst > 0.0 and prev_axis != -1 and axis != prev_axis:
        if axis == -1 or abs(force_base[axis]) <= (1.0 + hyst) * abs(force_base[prev_axis]):
            axis = prev_axis
    chosen, rival, count = _latch(axis, prev_axis, -1, int(S[S_PEND]), int(S[S_PEND + 1]), dwell)
    out[S_PEND] = rival
    out[S_PEND + 1] = count
    for i in range(3):
        trans[i] = 0.0
    if chosen != -1:
        trans[chosen] = force_base[chosen]
    axis = chosen
    # eq. (7)-(10) about the TCP's z axis
    m_b = np.empty(3)
    m_tcp = np.empty(3)
    _matvec(R_s, moment_sensor, m_b)
    _matTvec(R_tcp, m_b, m_tcp)
    e = np.empty(3)
    e[0] = m_tcp[0]
    e[1] = m_tcp[1]
    e[2] = 0.0
    m_xy = np.empty(3)
    _matvec(R_tcp, e, m_xy)
    e[0] = 0.0
    e[1] = 0.0
    e[2] = m_tcp[2]
    m_z = np.empty(3)
    _matvec(R_tcp, e, m_z)
    # groups.select_rotation, eq. (11)
    n_xy, n_z = _norm3(m_xy), _norm3(m_z)
    if n_xy > n_z:
        group = 1
    elif n_z > n_xy:
        group = 2
    else:
        group = 0
    if hyst > 0.0 and prev_rot != 0 and group != prev_rot:
        kept, other = (n_xy, n_z) if prev_rot == 1 else (n_z, n_xy)
        if other <= (1.0 + hyst) * kept:
            group = prev_rot
    group, rival, count = _latch(
        group, prev_rot, 0, int(S[S_PENDROT]), int(S[S_PENDROT + 1]), dwell
    )
    out[S_PENDROT] = rival
    out[S_PENDROT + 1] = count
    for i in range(3):
        rot[i] = m_xy[i] if group == 1 else (m_z[i] if group == 2 else 0.0)
    if mode == 1:  # exclusive: spin or tilt above tau_r wins over the translation
        if group != 0 and _norm3(rot) > tau_r:
            for i in range(3):
                trans[i] = 0.0
            axis = -1
        else:
            for i in range(3):
                rot[i] = 0.0
            group = 0
    return axis, group


def step_kernel(
    P: Array, S: Array, force: Array, torque: Array, p_tcp: Array, R_tcp: Array, p_s: Array,
    R_s: Array, J_m: Array, p_fb: Array, R_fb: Array, J_c: Array, out: Array,
) -> None:  # fmt: skip
    """:func:`controller.step` into ``out``: the new state (layout ``S_*``), then the results.

    Args:
        P, S: the parameters and the state (:func:`pack_params`, :func:`pack_state`).
        force, torque: the raw F/T reading in the sensor frame [N, N·m].
        p_tcp, R_tcp, p_s, R_s, J_m: the kinematics at the measured joints.
        p_fb, R_fb: the TCP pose the hold feedback compares with the reference.
        J_c: the Jacobian at the command, which integrates it.
        out: ``unpack_sizes(n)[0]`` values, written.
    """
    n = int(P[P_N])
    dt = P[P_DT]
    res = S_FIXED + 3 * n
    j = P_JOINTS
    # 1-2: compensation, eq. (1)-(6), and the moment about the grip point
    mg = np.empty(3)
    weight = np.empty(3)
    for i in range(3):
        mg[i] = P[P_MASS] * P[P_GRAV + i]
    _matTvec(R_s, mg, weight)
    gt = np.empty(3)
    _cross(P[P_COM : P_COM + 3], weight, gt)
    hf = np.empty(3)
    ht = np.empty(3)
    for i in range(3):
        hf[i] = force[i] - P[P_FBIAS + i] - weight[i]
        ht[i] = torque[i] - P[P_TBIAS + i] - gt[i]
        out[res + R_HAND + i] = hf[i]
        out[res + R_HAND + 3 + i] = ht[i]
    gx = np.empty(3)
    _cross(P[P_GRIP : P_GRIP + 3], hf, gx)
    m_s = np.empty(3)
    for i in range(3):
        m_s[i] = ht[i] - gx[i]
    f_b = np.empty(3)
    _matvec(R_s, hf, f_b)
    # 3: axis lock
    lock = int(P[P_LOCK])
    if lock != 0:
        Rl = np.eye(3)
        if lock == 3:
            for r in range(3):
                for c in range(3):
                    Rl[r, c] = P[P_RUSER + 3 * r + c]
        elif lock == 2:
            for r in range(3):
                for c in range(3):
                    Rl[r, c] = R_tcp[r, c]
        lin = np.empty((3, 3))
        ang = np.empty((3, 3))
        for r in range(3):
            for c in range(3):
                sl = 0.0
                sa = 0.0
                for k in range(3):
                    sl += Rl[r, k] * P[P_MASK + k] * Rl[c, k]
                    sa += Rl[r, k] * P[P_MASK + 3 + k] * Rl[c, k]
                lin[r, c] = sl
                ang[r, c] = sa
        tmp = np.empty(3)
        for i in range(3):
            tmp[i] = f_b[i]
        _matvec(lin, tmp, f_b)
        mb = np.empty(3)
        _matvec(R_s, m_s, mb)
        _matvec(ang, mb, tmp)
        _matTvec(R_s, tmp, m_s)
    tau_r = P[P_TAUR] + P[P_GRIPU] * _norm3(hf)
    trans = np.empty(3)
    rot = np.empty(3)
    axis, group = _select(P, S, f_b, m_s, R_s, R_tcp, tau_r, trans, rot, out)
    for i in range(3):
        out[res + R_FORCE + i] = trans[i]
        out[res + R_MOMENT + i] = rot[i]
    # 4: eq. (18)-(19), speed caps, the rotation's inertia, bounded acceleration
    v = np.empty(3)
    w = np.empty(3)
    _deadband(trans, P[P_FR], P[P_B], v)
    _deadband(rot, tau_r, P[P_BETA], w)
    _clamp_norm(v, P[P_VMAX])
    _clamp_norm(w, P[P_WMAX])
    if P[P_RINERT] > 0.0:  # admittance.inertial_velocity, eq. (13)
        alpha = -math.expm1(-dt * P[P_BETA] / P[P_RINERT])
        for i in range(3):
            w[i] = S[S_TWIST + 3 + i] + alpha * (w[i] - S[S_TWIST + 3 + i])
    _rate_limit(v, S[S_TWIST : S_TWIST + 3], P[P_AMAXL] * dt)
    _rate_limit(w, S[S_TWIST + 3 : S_TWIST + 6], P[P_AMAXA] * dt)
    # 5: hold towards the reference pose, then the caps on the sum
    R_ref = np.empty((3, 3))
    for r in range(3):
        for c in range(3):
            R_ref[r, c] = S[S_RREF + 3 * r + c]
    E = np.empty((3, 3))
    for r in range(3):
        for c in range(3):
            E[r, c] = R_ref[r, 0] * R_fb[c, 0] + R_ref[r, 1] * R_fb[c, 1] + R_ref[r, 2] * R_fb[c, 2]
    r_err = np.empty(3)
    _log_so3(E, r_err)
    twist = np.empty(6)
    for i in range(3):
        twist[i] = v[i] + P[P_KP] * (S[S_PREF + i] - p_fb[i])
        twist[3 + i] = w[i] + P[P_KR] * r_err[i]
    _clamp_norm(twist[:3], P[P_VMAX])
    _clamp_norm(twist[3:], P[P_WMAX])
    # 6: eq. (21), limits, integration
    q_prev = S[S_FIXED : S_FIXED + n]
    qdot = np.empty(n)
    scale, sigma_min, lam = _joint_motion(
        P, J_c, twist, q_prev, S[S_FIXED + n : S_FIXED + 2 * n], S[S_HASREST] != 0.0,
        S[S_SIGMA], qdot,
    )  # fmt: skip
    for i in range(n):
        out[S_FIXED + i] = q_prev[i] + qdot[i] * dt
    for i in range(3):
        out[S_PREF + i] = S[S_PREF + i] + v[i] * scale * dt
    dw = np.empty(3)
    for i in range(3):
        dw[i] = w[i] * scale * dt
    Rx = np.empty((3, 3))
    _exp_so3(dw, Rx)
    for r in range(3):
        for c in range(3):
            out[S_RREF + 3 * r + c] = (
                Rx[r, 0] * R_ref[0, c] + Rx[r, 1] * R_ref[1, c] + Rx[r, 2] * R_ref[2, c]
            )
    # 7: deflection feed-forward, then the step sent within the joint and TCP limits
    translating = v[0] != 0.0 or v[1] != 0.0 or v[2] != 0.0
    rotating = w[0] != 0.0 or w[1] != 0.0 or w[2] != 0.0
    q_cmd = out[S_FIXED : S_FIXED + n]
    q_out = out[S_FIXED + 2 * n : S_FIXED + 3 * n]
    for i in range(n):
        q_out[i] = q_cmd[i]
    for i in range(6):
        out[S_FF + i] = S[S_FF + i]
    out[S_HASFF] = S[S_HASFF]
    if P[P_FF] != 0.0:
        cutoff = P[P_FFCUT] if (translating or rotating) else P[P_FFREST]
        alpha = 1.0 - math.exp(-2.0 * math.pi * cutoff * dt)
        ff = out[S_FF : S_FF + 6]
        for i in range(3):
            now_f = force[i] - P[P_FBIAS + i]
            now_t = torque[i] - P[P_TBIAS + i]
            if S[S_HASFF] == 0.0:
                ff[i] = now_f
                ff[3 + i] = now_t
            else:
                ff[i] = S[S_FF + i] + alpha * (now_f - S[S_FF + i])
                ff[3 + i] = S[S_FF + 3 + i] + alpha * (now_t - S[S_FF + 3 + i])
        out[S_HASFF] = 1.0
        # controller.fed_forward: at rest the tool's weight and eq. (F1)'s share beyond it
        used = ff
        if not (translating or rotating) and P[P_FFHAND] > 0.0:
            h = math.sqrt(hf[0] * hf[0] + hf[1] * hf[1] + hf[2] * hf[2])
            share = min(1.0, max(0.0, h / P[P_FFHAND] - 1.0))
            if share < 1.0:
                used = np.empty(6)
                for i in range(3):  # the weight w_g = w - w_h, as controller.fed_forward
                    g = (force[i] - P[P_FBIAS + i]) - hf[i]
                    used[i] = g + share * (ff[i] - g)
                    g = (torque[i] - P[P_TBIAS + i]) - ht[i]
                    used[3 + i] = g + share * (ff[3 + i] - g)
        # controller.deflection: (J^T [R f; R tau - (p_tcp - p_s) x R f]) / K, measured J
        wf = np.empty(3)
        wt = np.empty(3)
        _matvec(R_s, used[:3], wf)
        _matvec(R_s, used[3:], wt)
        off = np.empty(3)
        for i in range(3):
            off[i] = p_tcp[i] - p_s[i]
        ox = np.empty(3)
        _cross(off, wf, ox)
        wrench = np.empty(6)
        for i in range(3):
            wrench[i] = wf[i]
            wrench[3 + i] = wt[i] - ox[i]
        for i in range(n):
            acc = 0.0
            for r in range(6):
                acc += J_m[r, i] * wrench[r]
            q_out[i] = q_cmd[i] - acc / P[j + 3 * n + i]
    if P[P_LAG] != 0.0:  # controller.servo_lag, eq. (S4)
        for i in range(n):
            q_out[i] = q_out[i] + (
                P[j + 4 * n + i] * math.tanh(qdot[i] / P[P_LAGV]) + P[j + 5 * n + i] * qdot[i]
            )
    if S[S_HASSENT] != 0.0:
        q_sent = S[S_FIXED + 2 * n : S_FIXED + 3 * n]
        dq = np.empty(n)
        qd = np.empty(n)
        for i in range(n):
            dq[i] = q_out[i] - q_sent[i]
            qd[i] = dq[i] / dt
        # controller.command_scale
        peak = 0.0
        for i in range(n):
            r = abs(qd[i]) / P[j + 2 * n + i]
            if r > peak or i == 0:
                peak = r
        cs = 1.0 if peak <= 1.0 else 1.0 / peak
        tcp = np.zeros(6)
        for r in range(6):
            for i in range(n):
                tcp[r] += J_c[r, i] * qd[i]
        lin = _norm3(tcp[:3])
        ang = _norm3(tcp[3:])
        if lin > P[P_VMAX]:
            cs = min(cs, P[P_VMAX] / lin)
        if ang > P[P_WMAX]:
            cs = min(cs, P[P_WMAX] / ang)
        for i in range(n):
            q_out[i] = q_sent[i] + dq[i] * cs
    out[S_HASSENT] = 1.0
    # the new state and the results
    for i in range(3):
        out[S_TWIST + i] = v[i] * scale
        out[S_TWIST + 3 + i] = w[i] * scale
        out[res + R_TWIST + i] = twist[i] * scale
        out[res + R_TWIST + 3 + i] = twist[3 + i] * scale
    out[S_AXIS] = axis if translating else -1
    # the chosen group is kept while its moment is above LATCH_FRACTION of tau_r (controller.step)
    out[S_ROT] = group if (rotating or _norm3(rot) >= LATCH_FRACTION * tau_r) else 0
    out[res + R_ROTATING] = 1.0 if rotating else 0.0
    out[S_HASREST] = S[S_HASREST]
    for i in range(n):
        out[S_FIXED + n + i] = S[S_FIXED + n + i]
    out[S_SIGMA] = sigma_min
    out[res + R_SIGMA] = sigma_min
    out[res + R_DAMPING] = lam
    out[res + R_SCALE] = scale


def _tcp_from_flange(T_flange: Array, J_flange: Array, T_flange_x: Array, p: Array, R: Array,
                     J: Array) -> None:  # fmt: skip
    """Kinematics.compute's tool offset: the pose of frame x (T_base_flange T_flange_x) and,
    when ``J`` has rows, the Jacobian at its origin, J_lin - [p_x - p_flange]x J_ang."""
    for r in range(3):
        for c in range(3):
            R[r, c] = (
                T_flange[r, 0] * T_flange_x[0, c]
                + T_flange[r, 1] * T_flange_x[1, c]
                + T_flange[r, 2] * T_flange_x[2, c]
            )
        p[r] = (
            T_flange[r, 0] * T_flange_x[0, 3]
            + T_flange[r, 1] * T_flange_x[1, 3]
            + T_flange[r, 2] * T_flange_x[2, 3]
            + T_flange[r, 3]
        )
    if J.shape[0] == 0:
        return
    o0 = p[0] - T_flange[0, 3]
    o1 = p[1] - T_flange[1, 3]
    o2 = p[2] - T_flange[2, 3]
    for i in range(J_flange.shape[1]):
        a0, a1, a2 = J_flange[3, i], J_flange[4, i], J_flange[5, i]
        J[0, i] = J_flange[0, i] - (o1 * a2 - o2 * a1)
        J[1, i] = J_flange[1, i] - (o2 * a0 - o0 * a2)
        J[2, i] = J_flange[2, i] - (o0 * a1 - o1 * a0)
        J[3, i] = a0
        J[4, i] = a1
        J[5, i] = a2


def snapshot_kernel(T_flange: Array, J_flange: Array, T_flange_tcp: Array,
                    T_flange_sensor: Array, out: Array) -> None:  # fmt: skip
    """The arrays of ``Kinematics.compute``'s snapshot from the flange pose and Jacobian, into
    ``out`` (layout ``K_*``: p_tcp, R_tcp, p_sensor, R_sensor, then J row-major)."""
    n = J_flange.shape[1]
    p = np.empty(3)
    R = np.empty((3, 3))
    J = np.empty((6, n))
    _tcp_from_flange(T_flange, J_flange, T_flange_tcp, p, R, J)
    for i in range(3):
        out[K_PTCP + i] = p[i]
        for c in range(3):
            out[K_RTCP + 3 * i + c] = R[i, c]
    for r in range(6):
        for i in range(n):
            out[K_J + r * n + i] = J[r, i]
    _tcp_from_flange(T_flange, J_flange, T_flange_sensor, p, R, J[:0])
    for i in range(3):
        out[K_PS + i] = p[i]
        for c in range(3):
            out[K_RS + 3 * i + c] = R[i, c]


def step_flange_kernel(
    P: Array, S: Array, force: Array, torque: Array, p_tcp: Array, R_tcp: Array, p_s: Array,
    R_s: Array, J_m: Array, T_flange_cmd: Array, J_flange_cmd: Array, T_flange_tcp: Array,
    out: Array,
) -> None:  # fmt: skip
    """:func:`step_kernel` with the command's kinematics from its flange pose and Jacobian;
    the hold feedback is the measured TCP, or the command's with ``P[P_FBCMD]``."""
    n = J_flange_cmd.shape[1]
    p_c = np.empty(3)
    R_c = np.empty((3, 3))
    J_c = np.empty((6, n))
    _tcp_from_flange(T_flange_cmd, J_flange_cmd, T_flange_tcp, p_c, R_c, J_c)
    if P[P_FBCMD] != 0.0:
        step_kernel(P, S, force, torque, p_tcp, R_tcp, p_s, R_s, J_m, p_c, R_c, J_c, out)
    else:
        step_kernel(P, S, force, torque, p_tcp, R_tcp, p_s, R_s, J_m, p_tcp, R_tcp, J_c, out)


# -- the measured kinematics, as numpy computes them ----------------------------------------


def _fma(a: float, b: float, c: float) -> float:
    """a * b + c rounded once (IEEE 754 fused multiply-add); ``hgcli.compiled`` binds LLVM's
    ``llvm.fma.f64`` in its place (this one, exact in rationals, is for the uncompiled runs)."""
    if not (math.isfinite(a) and math.isfinite(b) and math.isfinite(c)):
        return a * b + c
    return float(Fraction(a) * Fraction(b) + Fraction(c))


def _matmul_row(A: Array, r: int, B: Array, c: int, m: int) -> float:
    """(A B)[r, c] over the first ``m`` terms as numpy's matmul gives it for these small
    contiguous float64 matrices (OpenBLAS's dgemm: one fused multiply-add per term, from zero,
    in index order), so that :func:`measured_kernel` reproduces ``Kinematics.compute``."""
    acc = 0.0
    for k in range(m):
        acc = _fma(A[r, k], B[k, c], acc)
    return acc


def _frame_as_numpy(T_flange: Array, T_flange_x: Array, p: Array, R: Array) -> None:
    """The pose of frame x, ``T_flange @ T_flange_x``, as numpy's 4 x 4 product computes it."""
    for r in range(3):
        for c in range(3):
            R[r, c] = _matmul_row(T_flange, r, T_flange_x, c, 4)
        p[r] = _matmul_row(T_flange, r, T_flange_x, 3, 4)


def measured_kernel(T_flange: Array, J_flange: Array, T_flange_tcp: Array,
                    T_flange_sensor: Array, out: Array) -> None:  # fmt: skip
    """``Kinematics.compute``'s snapshot arrays from the flange pose and Jacobian, into ``out``
    (layout ``K_*``), with its arithmetic: the products as numpy's matmul computes them
    (:func:`_matmul_row`), J_lin - [p_tcp - p_flange]x J_ang with [o]x as ``spatial.skew``
    builds it. The same values, bit for bit, as the numpy snapshot where numpy's BLAS is the
    one this was checked with (``tests/test_tick_fast.py``), and to rounding elsewhere."""
    n = J_flange.shape[1]
    p = np.empty(3)
    R = np.empty((3, 3))
    _frame_as_numpy(T_flange, T_flange_tcp, p, R)
    for i in range(3):
        out[K_PTCP + i] = p[i]
        for c in range(3):
            out[K_RTCP + 3 * i + c] = R[i, c]
    o0 = p[0] - T_flange[0, 3]
    o1 = p[1] - T_flange[1, 3]
    o2 = p[2] - T_flange[2, 3]
    S = np.empty((3, 3))  # spatial.skew(o)
    S[0, 0], S[0, 1], S[0, 2] = 0.0, -o2, o1
    S[1, 0], S[1, 1], S[1, 2] = o2, 0.0, -o0
    S[2, 0], S[2, 1], S[2, 2] = -o1, o0, 0.0
    A = np.empty((3, n))
    for r in range(3):
        for c in range(n):
            A[r, c] = J_flange[3 + r, c]
    for r in range(3):
        for c in range(n):
            out[K_J + r * n + c] = J_flange[r, c] - _matmul_row(S, r, A, c, 3)
            out[K_J + (3 + r) * n + c] = J_flange[3 + r, c]
    _frame_as_numpy(T_flange, T_flange_sensor, p, R)
    for i in range(3):
        out[K_PS + i] = p[i]
        for c in range(3):
            out[K_RS + 3 * i + c] = R[i, c]


def step_measured_kernel(P: Array, S: Array, W: Array, K: Array, T_flange_cmd: Array,
                         J_flange_cmd: Array, T_flange_tcp: Array, out: Array) -> None:  # fmt: skip
    """:func:`step_flange_kernel` with fewer arguments: the raw wrench as one array ``W``
    (force, torque) and the measured kinematics as :func:`measured_kernel`'s output ``K``.

    The same step, value for value: the arrays are the ones :func:`step_flange_kernel` would
    be given, copied out of ``K`` (each argument costs the caller's dispatch about as much as
    a kernel's whole arithmetic)."""
    n = J_flange_cmd.shape[1]
    R_tcp = np.empty((3, 3))
    R_s = np.empty((3, 3))
    for r in range(3):
        for c in range(3):
            R_tcp[r, c] = K[K_RTCP + 3 * r + c]
            R_s[r, c] = K[K_RS + 3 * r + c]
    J_m = np.empty((6, n))
    for r in range(6):
        for c in range(n):
            J_m[r, c] = K[K_J + r * n + c]
    step_flange_kernel(
        P, S, W[0:3], W[3:6], K[K_PTCP : K_PTCP + 3], R_tcp, K[K_PS : K_PS + 3], R_s, J_m,
        T_flange_cmd, J_flange_cmd, T_flange_tcp, out,
    )  # fmt: skip


# -- the `joint-torque` wrench source ---------------------------------------------------------
# Its parameters, JT[...]: the singular value cutoff, the low-pass's step, whether the filter
# holds a value (0 / 1), then the joints' torque offsets (n).
JT_CUTOFF = 0
JT_ALPHA = 1
JT_STARTED = 2
JT_BIAS = 3


def joint_torque_params(n: int, sigma_cutoff: float, alpha: float,
                        bias: Array | None = None) -> Array:  # fmt: skip
    """:func:`joint_torque_kernel`'s parameters ``P`` for ``n`` joints, the filter empty: the
    singular value cutoff, the low-pass's step ``alpha`` and the joints' torque offsets
    (zero where None)."""
    P = np.zeros(JT_BIAS + n)
    P[JT_CUTOFF], P[JT_ALPHA] = sigma_cutoff, alpha
    if bias is not None:
        P[JT_BIAS:] = bias
    return P


def joint_torque_kernel(P: Array, J: Array, tau: Array, R_s: Array, p_tcp: Array, p_s: Array,
                        B: Array, W: Array, out: Array) -> bool:  # fmt: skip
    """The `joint-torque` source's estimate, filtered in place into ``out`` (the sensor frame,
    moment about the sensor origin): ``JointTorqueWrenchSource.read`` of
    ``plugins/hg_jointtorque``, whose numpy is its specification. False, and nothing changed,
    where a torque is not finite.

    w = (J^T)^+ (tau - bias) with the singular values at or below the cutoff dropped: with
    one-sided Jacobi on A = J^T (:func:`_jacobi`: A W = B, B's columns orthogonal of norms
    sigma), A^+ = W diag(1 / sigma^2) B^T. Then the moment is moved from the TCP to the sensor
    origin, both vectors into the sensor frame, and the first-order low-pass applied
    (``out`` = w on the first call, ``JT_STARTED`` then set). ``B`` (n x 6) and ``W`` (6 x 6)
    are scratch.
    """
    n = J.shape[1]
    for i in range(n):
        if not math.isfinite(tau[i]):
            return False
    sig = np.empty(6)
    _jacobi(J, B, W, sig)
    y = np.empty(6)
    for c in range(6):
        y[c] = 0.0
        if sig[c] > P[JT_CUTOFF]:
            acc = 0.0
            for i in range(n):
                acc += B[i, c] * (tau[i] - P[JT_BIAS + i])
            y[c] = acc / (sig[c] * sig[c])
    w = np.empty(6)
    for r in range(6):
        acc = 0.0
        for c in range(6):
            acc += W[r, c] * y[c]
        w[r] = acc
    d = np.empty(3)
    for i in range(3):
        d[i] = p_tcp[i] - p_s[i]
    m = np.empty(3)
    _cross(d, w[:3], m)
    for i in range(3):
        m[i] += w[3 + i]
    ws = np.empty(6)
    _matTvec(R_s, w[:3], ws[:3])
    _matTvec(R_s, m, ws[3:])
    if P[JT_STARTED] == 0.0:
        for i in range(6):
            out[i] = ws[i]
        P[JT_STARTED] = 1.0
    else:
        a = P[JT_ALPHA]
        for i in range(6):
            out[i] = out[i] + a * (ws[i] - out[i])
    return True


TICK_MEASURED = 0  # tick_kernel's ``what``: measured_kernel
TICK_STEP = 1  # step_measured_kernel
TICK_JOINT_TORQUE = 2  # joint_torque_kernel


def tick_kernel(what: int, P: Array, S: Array, W: Array, K: Array, T_flange: Array,
                J_flange: Array, T_flange_tcp: Array, T_flange_sensor: Array,
                out: Array) -> bool:  # fmt: skip
    """The loop's kernels behind one entry point (one machine code to load before a run):
    ``what`` :data:`TICK_MEASURED`, :func:`measured_kernel` into ``K`` (at the measured
    joints' flange pose and Jacobian); :data:`TICK_STEP`, :func:`step_measured_kernel` into
    ``out`` (at the command's); :data:`TICK_JOINT_TORQUE`, the `joint-torque` source's
    :func:`joint_torque_kernel` with its arguments (P, J, tau, R_s, p_tcp, p_s, B, W, out) in
    the slots (P, J_flange, S, T_flange, W, K, T_flange_tcp, T_flange_sensor, out), its
    result returned (the others return True). The arguments one does not read are passed
    unread."""
    if what == 0:
        measured_kernel(T_flange, J_flange, T_flange_tcp, T_flange_sensor, K)
    elif what == 1:
        step_measured_kernel(P, S, W, K, T_flange, J_flange, T_flange_tcp, out)
    else:
        return joint_torque_kernel(P, J_flange, S, T_flange, W, K, T_flange_tcp,
                                   T_flange_sensor, out)  # fmt: skip
    return True


#: The functions a caller of the kernels calls (the others are called by them).
ENTRY_POINTS = ("step_kernel", "step_flange_kernel", "snapshot_kernel", "tick_kernel")

#: The functions to compile, callees first, with their signatures (numba's notation).
KERNELS = (
    ("_norm3", "float64(float64[:])"),
    ("_matvec", "void(float64[:, :], float64[:], float64[:])"),
    ("_matTvec", "void(float64[:, :], float64[:], float64[:])"),
    ("_cross", "void(float64[:], float64[:], float64[:])"),
    ("_clamp_norm", "void(float64[:], float64)"),
    ("_deadband", "void(float64[:], float64, float64, float64[:])"),
    ("_rate_limit", "void(float64[:], float64[:], float64)"),
    ("_log_so3", "void(float64[:, :], float64[:])"),
    ("_exp_so3", "void(float64[:], float64[:, :])"),
    ("_latch", "UniTuple(int64, 3)(int64, int64, int64, int64, int64, int64)"),
    ("_jacobi", "void(float64[:, :], float64[:, :], float64[:, :], float64[:])"),
    (
        "_joint_motion",
        "UniTuple(float64, 3)(float64[:], float64[:, :], float64[:], float64[:], float64[:],"
        " boolean, float64, float64[:])",
    ),
    (
        "_select",
        "UniTuple(int64, 2)(float64[:], float64[:], float64[:], float64[:], float64[:, :],"
        " float64[:, :], float64, float64[:], float64[:], float64[:])",
    ),
    (
        "step_kernel",
        "void(float64[:], float64[:], float64[:], float64[:], float64[:], float64[:, :],"
        " float64[:], float64[:, :], float64[:, :], float64[:], float64[:, :], float64[:, :],"
        " float64[:])",
    ),
    (
        "_tcp_from_flange",
        "void(float64[:, :], float64[:, :], float64[:, :], float64[:], float64[:, :],"
        " float64[:, :])",
    ),
    (
        "snapshot_kernel",
        "void(float64[:, :], float64[:, :], float64[:, :], float64[:, :], float64[:])",
    ),
    (
        "step_flange_kernel",
        "void(float64[:], float64[:], float64[:], float64[:], float64[:], float64[:, :],"
        " float64[:], float64[:, :], float64[:, :], float64[:, :], float64[:, :],"
        " float64[:, :], float64[:])",
    ),
    ("_matmul_row", "float64(float64[:, :], int64, float64[:, :], int64, int64)"),
    ("_frame_as_numpy", "void(float64[:, :], float64[:, :], float64[:], float64[:, :])"),
    (
        "measured_kernel",
        "void(float64[:, :], float64[:, :], float64[:, :], float64[:, :], float64[:])",
    ),
    (
        "step_measured_kernel",
        "void(float64[:], float64[:], float64[:], float64[:], float64[:, :], float64[:, :],"
        " float64[:, :], float64[:])",
    ),
    (
        "joint_torque_kernel",
        "boolean(float64[:], float64[:, :], float64[:], float64[:, :], float64[:], float64[:],"
        " float64[:, :], float64[:, :], float64[:])",
    ),
    (
        "tick_kernel",
        "boolean(int64, float64[:], float64[:], float64[:], float64[:], float64[:, :],"
        " float64[:, :], float64[:, :], float64[:, :], float64[:])",
    ),
)
