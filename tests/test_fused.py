"""The compiled control step against the numpy one, its specification.

``hgcli.core.controller.step`` is the oracle: on random states, readings, poses and parameters
(every mode, the axis lock in each frame, feed-forward, hold gains, null space, the limits and
the latching), the compiled step (``hgcli.compiled``, numba) must give the same result to
1e-12 (relative to a value's size where it exceeds 1). The same comparison
runs the kernels uncompiled (plain Python), which tells a bug of the kernels from one of the
compilation.
"""

from __future__ import annotations

import json
import os
import subprocess
import sys
import textwrap
from dataclasses import replace

import numpy as np
import pytest
from hypothesis import HealthCheck, assume, given, settings
from hypothesis import strategies as st

from hgcli import compiled, loop, session
from hgcli.core import compensation, controller, fused
from hgcli.core.control_params import (
    AdmittanceParams,
    AxisLock,
    Deadband,
    FeedforwardParams,
    GroupParams,
    HoldParams,
    IkParams,
    Mode,
    ServoLagParams,
)
from hgcli.core.groups import Rotation
from hgcli.core.spatial import Wrench, exp_so3, log_so3
from hgcli.plugin_api import RobotState, WrenchSample
from hgcli.robot_model import read_limits

TOL = 1e-12
LIMITS = read_limits()
HOME = np.deg2rad([0.0, 30.0, 0.0, -90.0, 0.0, 60.0, 0.0])


@pytest.fixture(scope="module")
def engine():
    return compiled.fused_step


def difference(x: object, y: object) -> float:
    """The largest difference of two arrays, relative to their size where it exceeds 1."""
    x, y = np.asarray(x, dtype=float), np.asarray(y, dtype=float)
    if np.array_equal(x, y):  # also both inf
        return 0.0
    return float(np.max(np.abs(x - y)) / max(1.0, float(np.max(np.abs(x)))))


def differences(a: controller.StepResult, b: controller.StepResult) -> dict[str, float]:
    """The largest difference of each field of two results (inf: None against a value, or a
    different discrete choice)."""
    out: dict[str, float] = {}
    for name in a._fields:
        x, y = getattr(a, name), getattr(b, name)
        if name != "state":
            out[name] = difference(x, y)
            continue
        for field in controller.ControlState.__dataclass_fields__:
            u, v = getattr(x, field), getattr(y, field)
            if u is None or v is None:
                out[f"state.{field}"] = 0.0 if u is None and v is None else np.inf
            else:
                out[f"state.{field}"] = difference(u, v)
    for name in ("axis", "rotation"):
        if getattr(a, name) != getattr(b, name) or type(getattr(a, name)) is not type(
            getattr(b, name)
        ):
            out[name] = np.inf
    return out


#: [N, N·m] below this the hand wrench along the free axes is rounding noise (1e-18 when the
#: reading cancels the tool's weight): which axis or group is the largest is then the last
#: bit's choice, in both steps. The motion itself must still agree.
NOISE = 1e-9
_CHOICES = {
    "axis": ("force_cmd_base", ("axis", "state.axis", "state.pending")),
    "rotation": ("moment_cmd_base", ("rotation", "state.rotation", "state.pending_rotation")),
}


def assert_same(a: controller.StepResult, b: controller.StepResult) -> None:
    bad = {k: v for k, v in differences(a, b).items() if not v <= TOL}
    for command, fields in _CHOICES.values():
        if max(np.linalg.norm(getattr(a, command)), np.linalg.norm(getattr(b, command))) < NOISE:
            for name in fields:
                bad.pop(name, None)
    assert not bad, bad


# -- random inputs ------------------------------------------------------------------------------

unit = st.floats(-1.0, 1.0)


def vec(n: int, scale: float = 1.0):
    return st.lists(unit, min_size=n, max_size=n).map(lambda v: scale * np.array(v))


@st.composite
def params_strategy(draw, base):
    n = LIMITS.q_min.size
    frame = draw(st.sampled_from(["base", "tool", "user", "none"]))
    mask = np.array(draw(st.lists(st.sampled_from([0.0, 1.0]), min_size=6, max_size=6)))
    if frame == "none":
        mask = np.ones(6)
    lock = AxisLock(
        mask=mask,
        in_tool=frame == "tool",
        R_base_user=exp_so3(draw(vec(3, 3.0))) if frame == "user" else None,
    )
    groups = GroupParams(
        mode=draw(st.sampled_from(list(Mode))),
        hysteresis=draw(st.sampled_from([0.0, 0.15, 0.5])),
        switch_dwell=draw(st.sampled_from([0.0, 0.001, 0.003, 0.05])),
        axis_lock=lock,
    )
    # Dead-bands above zero: with a zero one, a hand wrench of rounding noise (1e-18 N: the
    # reading cancels the tool's weight) would move the arm along whichever axis the noise
    # makes largest, in both steps a coin toss of the last bit.
    admittance = AdmittanceParams(
        translation=Deadband(draw(st.floats(0.5, 8.0)), draw(st.floats(20.0, 400.0))),
        rotation=Deadband(draw(st.floats(0.05, 1.0)), draw(st.floats(0.5, 5.0))),
        grip_uncertainty=draw(st.sampled_from([0.0, 0.03])),
        max_tcp_speed=draw(st.sampled_from([np.inf, 0.25, 0.02])),
        max_tcp_angular_speed=draw(st.sampled_from([np.inf, 1.0, 0.05])),
        max_linear_acceleration=draw(st.sampled_from([np.inf, 1.0, 0.1])),
        max_angular_acceleration=draw(st.sampled_from([np.inf, 4.0, 0.2])),
        rotation_inertia=draw(st.sampled_from([0.0, 0.2, 2.0])),
    )
    hold = HoldParams(
        gain_linear=draw(st.sampled_from([0.0, 10.0, 30.0])),
        gain_angular=draw(st.sampled_from([0.0, 10.0])),
    )
    qdot_max = LIMITS.qdot_max * draw(st.sampled_from([1.0, 0.05, 0.001]))
    ik = IkParams(
        q_min=LIMITS.q_min,
        q_max=LIMITS.q_max,
        qdot_max=qdot_max,
        soft_margin=draw(st.sampled_from([np.deg2rad(10.0), np.deg2rad(40.0)])),
        hard_margin=draw(st.sampled_from([np.deg2rad(2.0), np.deg2rad(15.0)])),
        sigma_threshold=draw(st.sampled_from([0.0, 0.04, 0.3])),
        max_damping=draw(st.sampled_from([0.04, 0.1])),
        sigma_slow=draw(st.sampled_from([0.08, 0.5])),
        sigma_stop=draw(st.sampled_from([0.03, 0.2])),
        nullspace_gain=draw(st.sampled_from([0.0, 1.0])),
    )
    feedforward = draw(
        st.sampled_from(
            [
                None,
                FeedforwardParams(np.full(n, 1e4)),
                FeedforwardParams(np.full(n, 300.0)),
                # eq. (F1) off, and a hand force that the draws straddle (0.5-30 N)
                FeedforwardParams(np.full(n, 1e4), 2.0, 0.2, hand_force=0.0),
                FeedforwardParams(np.full(n, 1e4), 5.0, 50.0, hand_force=8.0),
            ]
        )
    )
    servo_lag = draw(
        st.sampled_from(
            [None, ServoLagParams(np.linspace(2e-5, 2e-3, n), np.full(n, 0.016)),
             ServoLagParams(np.full(n, 1e-3), np.zeros(n), smoothing=0.002)]
        )
    )
    tool = replace(
        base.tool,
        force_bias=draw(vec(3, 2.0)),
        torque_bias=draw(vec(3, 0.2)),
    )
    return replace(
        base,
        dt=draw(st.sampled_from([1e-3, 5e-3])),
        tool=tool,
        grip_in_sensor=draw(vec(3, 0.1)),
        groups=groups,
        admittance=admittance,
        hold=hold,
        ik=ik,
        feedforward=feedforward,
        servo_lag=servo_lag,
    )


def joints(draw, near_limit: bool):
    lo, hi = LIMITS.q_min, LIMITS.q_max
    u = np.array(draw(st.lists(st.floats(0.0, 1.0), min_size=7, max_size=7)))
    if near_limit:  # within 20 degrees of a limit on some joints
        edge = np.array(draw(st.lists(st.sampled_from([-1, 0, 1]), min_size=7, max_size=7)))
        u = np.where(edge < 0, 0.05 * u, np.where(edge > 0, 1.0 - 0.05 * u, u))
    return lo + (hi - lo) * u


@st.composite
def tick_strategy(draw, kinematics, params):
    """(state, raw reading, kin, kin_feedback, kin_command) for ``params``."""
    q = joints(draw, draw(st.booleans()))
    kin = kinematics.compute(q)
    assume(np.linalg.svd(kin.J_base_tcp, compute_uv=False)[-1] > 1e-3)
    q_cmd = q + draw(vec(7, 0.02))
    kc = kinematics.compute(q_cmd)
    assume(np.linalg.svd(kc.J_base_tcp, compute_uv=False)[-1] > 1e-3)
    fb = draw(st.sampled_from(["measured", "commanded", "other"]))
    kin_fb = {"measured": None, "commanded": kc, "other": kinematics.compute(q + 0.01)}[fb]
    # the pose reference: near the TCP, or turned far from it (up to 1 rad; near pi the
    # logarithm's own conditioning, 1 / (pi - angle), takes over: test_log_near_pi)
    turn = draw(st.sampled_from([0.001, 0.05, 1.0]))
    R_ref = exp_so3(draw(vec(3)) * turn / np.sqrt(3.0)) @ kin.R_base_tcp
    n = q.size
    state = controller.ControlState(
        q_cmd=q_cmd,
        p_ref=kin.p_base_tcp + draw(vec(3, 0.002)),
        R_ref=R_ref,
        twist=draw(vec(6, 0.05)),
        axis=draw(st.sampled_from([-1, 0, 1, 2])),
        rotation=draw(st.sampled_from(list(Rotation))),
        ff_wrench=draw(st.sampled_from([None, "w"])) and draw(vec(6, 10.0)),
        q_rest=draw(st.sampled_from([None, "q"])) and q + draw(vec(n, 0.3)),
        pending=(draw(st.sampled_from([-1, 0, 1, 2])), draw(st.integers(0, 60))),
        pending_rotation=(draw(st.sampled_from([0, 1, 2])), draw(st.integers(0, 60))),
        sigma=draw(st.sampled_from([np.inf, 0.02, 0.1, 1.0])),
        q_sent=draw(st.sampled_from([None, "q"])) and q_cmd + draw(vec(n, 1e-3)),
    )
    g = compensation.tool_gravity_wrench_in_sensor(kin.R_base_sensor, params.tool)
    force_scale = draw(st.sampled_from([0.5, 5.0, 30.0]))
    torque_scale = draw(st.sampled_from([0.05, 0.5, 3.0]))
    raw = Wrench(
        g.force + params.tool.force_bias + draw(vec(3, force_scale)),
        g.torque + params.tool.torque_bias + draw(vec(3, torque_scale)),
    )
    return state, raw, kin, kin_fb, kc


@st.composite
def case(draw, kinematics, base):
    params = draw(params_strategy(base))
    return params, draw(tick_strategy(kinematics, params))


@pytest.fixture(scope="module")
def base(tool, guide_config):
    return replace(session.control_params(guide_config, tool, LIMITS), engine="numpy")


def run_both(step, params, tick, ticks: int = 3):
    """``ticks`` ticks of both steps from the same start, each fed its own state."""
    state, raw, kin, kin_fb, kc = tick
    a_state = b_state = state
    for _ in range(ticks):
        a = controller.step(a_state, raw, kin, params, kin_fb, kc)
        b = step(b_state, raw, kin, params, kin_fb, kc)
        yield a, b
        a_state, b_state = a.state, b.state


SETTINGS = settings(
    max_examples=300, deadline=None, suppress_health_check=[HealthCheck.filter_too_much]
)


@SETTINGS
@given(data=st.data())
def test_compiled_step_is_the_numpy_step(kinematics, base, data) -> None:
    params, tick = data.draw(case(kinematics, base))
    step = compiled.fused_step(params)
    for a, b in run_both(step, params, tick):
        assert_same(a, b)


@settings(max_examples=40, deadline=None, suppress_health_check=[HealthCheck.filter_too_much])
@given(data=st.data())
def test_uncompiled_kernels_are_the_numpy_step(kinematics, base, data) -> None:
    # The kernels as plain Python: a divergence here is the kernels', not numba's.
    params, tick = data.draw(case(kinematics, base))
    for a, b in run_both(fused.FusedStep(fused), params, tick, ticks=2):
        assert_same(a, b)


def paper_push(kinematics, params, force=(1.0, 12.0, -0.5)):
    kin = kinematics.compute(HOME)
    g = compensation.tool_gravity_wrench_in_sensor(kin.R_base_sensor, params.tool)
    raw = Wrench(
        g.force + params.tool.force_bias + kin.R_base_sensor.T @ np.array(force),
        g.torque + params.tool.torque_bias,
    )
    return controller.initial_state(kin, HOME, params, raw), raw, kin


def test_every_path_is_reached(kinematics, base) -> None:
    # A long push with the shipped parameters: latching, hold and feed-forward on, the
    # compiled state carried tick to tick (its packed form is reused, not rebuilt).
    params = replace(base, engine="compiled")
    state, raw, kin = paper_push(kinematics, params)
    step = compiled.fused_step(params)
    a_state = b_state = state
    axes = set()
    for i in range(400):
        force = (1.0, 12.0, -0.5) if i < 200 else (14.0, 1.0, 0.5)  # y, then x: a switch
        _, raw, _ = paper_push(kinematics, params, force)
        kc_a = kinematics.compute(a_state.q_cmd)
        kc_b = kinematics.compute(b_state.q_cmd)
        a = controller.step(a_state, raw, kin, params, None, kc_a)
        b = step(b_state, raw, kin, params, None, kc_b)
        assert_same(a, b)
        axes.add(b.axis)
        a_state, b_state = a.state, b.state
    assert {0, 1} <= axes  # the switch from y to x, through the dwell


def test_flange_entry_is_the_numpy_step_with_the_command_kinematics(kinematics, base) -> None:
    state, raw, kin = paper_push(kinematics, base)
    step = compiled.fused_step(base)
    q_cmd = HOME + 0.01
    T, J = kinematics.flange(q_cmd)
    kc = kinematics.compute(q_cmd)
    state = replace(state, q_cmd=q_cmd)
    for commanded in (False, True):
        a = controller.step(state, raw, kin, base, kc if commanded else None, kc)
        b = step.step_flange(state, raw, kin, base, T, J, kinematics.T_flange_tcp, commanded)
        assert_same(a, b)


@given(axis=vec(3), gap=st.sampled_from([5e-5, 3e-5, 1e-5, 1e-6]))
def test_log_near_pi(axis, gap) -> None:
    # The kernels' logarithm takes the same near-pi branch as spatial.log_so3 (the step tests
    # stay below 1 rad: near pi a hold error's rotation vector is conditioned as 1 / gap).
    assume(np.linalg.norm(axis) > 0.1)
    R = exp_so3((np.pi - gap) * axis / np.linalg.norm(axis))
    out = np.empty(3)
    fused._log_so3(R, out)
    assert np.max(np.abs(out - log_so3(R))) <= TOL
    # negative control: without the branch, the generic formula is off by 1e-5 and more
    theta = np.arccos((np.trace(R) - 1.0) / 2.0)
    generic = (
        theta
        / (2.0 * np.sin(theta))
        * np.array([R[2, 1] - R[1, 2], R[0, 2] - R[2, 0], R[1, 0] - R[0, 1]])
    )
    assert np.max(np.abs(generic - log_so3(R))) > 1e-9


def test_compiled_snapshot_is_the_kinematics(kinematics) -> None:
    for q in (HOME, HOME + 0.3, LIMITS.q_min * 0.9):
        T, J = kinematics.flange(q)
        a = kinematics.compute(q)
        b = compiled.snapshot(T, J, q, kinematics.T_flange_tcp, kinematics.T_flange_sensor)
        for name in a.__dataclass_fields__:
            assert np.max(np.abs(getattr(a, name) - getattr(b, name))) <= TOL, name
        # negative control: without the tool's offset the TCP is the flange's, not the tool's
        c = compiled.snapshot(T, J, q, np.eye(4), kinematics.T_flange_sensor)
        assert np.max(np.abs(c.p_base_tcp - a.p_base_tcp)) > 1e-3
        assert np.max(np.abs(c.J_base_tcp - a.J_base_tcp)) > 1e-3


@pytest.mark.parametrize(
    "change",
    [
        lambda p: replace(p, hold=HoldParams(p.hold.gain_linear * 1.01, p.hold.gain_angular)),
        lambda p: replace(p, groups=replace(p.groups, mode=Mode.FREE)),
        lambda p: replace(p, feedforward=None),
        lambda p: replace(p, ik=replace(p.ik, qdot_max=p.ik.qdot_max * 1e-6)),
        lambda p: replace(p, servo_lag=ServoLagParams(np.full(7, 1e-3), np.full(7, 0.016))),
    ],
)
def test_negative_control_a_divergence_is_caught(kinematics, base, change) -> None:
    # The comparison must see a compiled step that computes something else: the same tick
    # with one parameter changed for the compiled side only.
    state, raw, kin = paper_push(kinematics, base)
    state = replace(state, p_ref=state.p_ref + 1e-4)  # a hold error for the gain to act on
    kc = kinematics.compute(HOME + 0.001)
    a = controller.step(state, raw, kin, base, None, kc)
    b = compiled.fused_step(base)(state, raw, kin, change(base), None, kc)
    with pytest.raises(AssertionError):
        assert_same(a, b)


def test_fewer_than_six_joints_fall_back_to_numpy(base) -> None:
    n = 5
    ik = replace(base.ik, q_min=base.ik.q_min[:n], q_max=base.ik.q_max[:n],
                 qdot_max=base.ik.qdot_max[:n])  # fmt: skip
    small = replace(base, ik=ik, feedforward=None)
    assert compiled.fused_step(small) is None
    assert compiled.fused_step(base) is not None  # negative control


def test_control_law_runs_the_engine_it_is_given(kinematics, base) -> None:
    numpy_law = loop.ControlLaw(kinematics, replace(base, engine="numpy"))
    compiled_law = loop.ControlLaw(kinematics, replace(base, engine="compiled"))
    assert numpy_law.engine == "numpy" and compiled_law.engine == "compiled"
    # both laws from the same reading, a few ticks: the same commands
    _, raw, kin = paper_push(kinematics, base)
    zeros = np.zeros(HOME.size)
    robot_state = RobotState(0.0, HOME.copy(), zeros, zeros, q_commanded=HOME.copy())
    sample = WrenchSample(time=0.0, wrench=raw)
    for law in (numpy_law, compiled_law):
        law.start(robot_state, kin, sample)
    for _ in range(20):
        a = numpy_law.step(robot_state, kin, sample)
        b = compiled_law.step(robot_state, kin, sample)
        assert_same(a.result, b.result)
        assert np.max(np.abs(a.q - b.q)) <= TOL


# -- start-up: the compiler is imported only when asked for ------------------------------------

PROBE = textwrap.dedent(
    """
    import json, sys
    sys.argv = ["hg", "--help"]
    from hgcli.cli import main
    try:
        main.main()
    except SystemExit:
        pass
    {extra}
    print(json.dumps(sorted({{m.split(".")[0] for m in sys.modules}})))
    """
)


def modules_after(code: str, env: dict[str, str] | None = None) -> set[str]:
    out = subprocess.run(
        [sys.executable, "-c", code],
        capture_output=True,
        text=True,
        check=True,
        env=env,
    )
    return set(json.loads(out.stdout.strip().splitlines()[-1]))


def test_help_does_not_import_the_compiler() -> None:
    found = modules_after(PROBE.format(extra=""))
    assert "hgcli" in found
    assert "numba" not in found and "llvmlite" not in found


def test_help_imports_neither_numpy_nor_pydantic() -> None:
    # hg --help in 0.36 s on this machine instead of 0.67: the commands import the config
    # (pydantic) and the status line (numpy) when they run, not when they are listed.
    found = modules_after(PROBE.format(extra=""))
    assert "numpy" not in found and "pydantic" not in found, found & {"numpy", "pydantic"}
    # negative control: the probe sees them once a command's module needs them
    assert {"numpy", "pydantic"} <= modules_after(PROBE.format(extra="import hgcli.config"))


def test_negative_control_the_probe_sees_the_compiler() -> None:
    extra = "from hgcli import compiled; compiled._numba()"
    assert "numba" in modules_after(PROBE.format(extra=extra))


def test_cache_goes_to_the_user_cache_not_the_package(tmp_path) -> None:
    # The package folder may be read-only: without NUMBA_CACHE_DIR the cache is the user's.
    env = {k: v for k, v in os.environ.items() if k not in ("NUMBA_CACHE_DIR", "XDG_CACHE_HOME")}
    env["HOME"] = str(tmp_path)
    code = "from hgcli import compiled; n = compiled._numba(); print(n.config.CACHE_DIR)"
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True,
                         check=True, env=env)  # fmt: skip
    assert out.stdout.strip() == str(tmp_path / ".cache" / "hgcli" / "numba")
    # negative control: a NUMBA_CACHE_DIR set by the user is kept
    env["NUMBA_CACHE_DIR"] = str(tmp_path / "mine")
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True,
                         check=True, env=env)  # fmt: skip
    assert out.stdout.strip() == str(tmp_path / "mine")
