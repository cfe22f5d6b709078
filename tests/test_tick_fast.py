"""The compiled tick's faster paths against the ones they replace.

``compiled.MeasuredKinematics`` (``Kinematics.flange`` + ``fused.measured_kernel``) must give
``Kinematics.compute``'s snapshot: to 1e-12 anywhere, and bit for bit where numpy's matmul
accumulates as the kernel does (checked here on a probe: OpenBLAS's dgemm on this machine).
``FusedStep.step_measured`` (8 kernel arguments, called past the dispatcher) must give
``step_flange``'s result bit for bit, and :func:`loop.run` with a compiled law must record
the same ticks through the new path as through the old one. Each has a negative control: the
comparison is shown to see a one-ulp difference or a perturbed input.
"""

from __future__ import annotations

import copy
import dataclasses
from dataclasses import replace

import numpy as np
import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st
from test_fused import LIMITS, assert_same, case

from hgcli import compiled, loop, session
from hgcli.core import compensation, controller, fused
from hgcli.core.spatial import Twist, Wrench, exp_so3
from hgcli.plugin_api import PluginContext
from hgcli.testing import MockRobot, MockRobotConfig, ScriptedWrenchConfig, ScriptedWrenchSource

TOL = 1e-12
FIELDS = ("q", "p_base_tcp", "R_base_tcp", "p_base_sensor", "R_base_sensor", "J_base_tcp")
SETTINGS = settings(
    max_examples=200, deadline=None, suppress_health_check=[HealthCheck.filter_too_much]
)


def _numpy_accumulates_as_the_kernel() -> bool:
    """Whether numpy's matmul of small matrices is the kernel's fused multiply-add chain here
    (the condition for bit-for-bit equality; to rounding otherwise)."""
    rng = np.random.default_rng(7)
    A, B = rng.normal(size=(3, 3)), rng.normal(size=(3, 7))
    C = A @ B
    return all(
        fused._matmul_row(A, r, B, c, 3) == C[r, c] for r in range(3) for c in range(7)
    )  # fmt: skip


BITWISE = _numpy_accumulates_as_the_kernel()


def with_tool(kinematics, T_tcp, T_sensor):
    """The same arm (its Pinocchio model and data shared) with other tool frames."""
    k = copy.copy(kinematics)
    k.T_flange_tcp, k.T_flange_sensor = T_tcp, T_sensor
    return k


def frame(rotvec, offset):
    T = np.eye(4)
    T[:3, :3] = exp_so3(np.asarray(rotvec))
    T[:3, 3] = offset
    return T


unit = st.floats(-1.0, 1.0)
vec3 = st.lists(unit, min_size=3, max_size=3).map(np.array)
joints = st.lists(st.floats(0.0, 1.0), min_size=7, max_size=7).map(
    lambda u: LIMITS.q_min + (LIMITS.q_max - LIMITS.q_min) * np.array(u)
)
tool_frames = st.one_of(
    st.just(None),  # the shipped tool's
    st.tuples(vec3, vec3, vec3, vec3).map(
        lambda v: (frame(3 * v[0], 0.2 * v[1]), frame(3 * v[2], 0.2 * v[3]))
    ),
)


@pytest.fixture(scope="module")
def base(tool, guide_config):
    return replace(session.control_params(guide_config, tool, LIMITS), engine="numpy")


def snapshot_gap(a, b) -> float:
    return max(float(np.max(np.abs(getattr(a, f) - getattr(b, f)))) for f in FIELDS)


def identical(a, b) -> bool:
    return all(np.array_equal(getattr(a, f), getattr(b, f)) for f in FIELDS)


@SETTINGS
@given(q=joints, frames=tool_frames)
def test_measured_kinematics_is_compute(kinematics, q, frames) -> None:
    k = kinematics if frames is None else with_tool(kinematics, *frames)
    measured = compiled.MeasuredKinematics(k)
    a, b = k.compute(q), measured(q)
    assert snapshot_gap(a, b) <= TOL
    if BITWISE:
        assert identical(a, b)
    assert measured.last is b
    assert all(getattr(b, f).base is measured.last_packed for f in FIELDS[1:])
    np.testing.assert_array_equal(measured.tcp_position(q), a.p_base_tcp)
    assert b.q is not q  # a copy, as compute's


@settings(max_examples=25, deadline=None)
@given(q=joints, frames=tool_frames)
def test_uncompiled_measured_kernel_is_the_compiled(kinematics, q, frames) -> None:
    k = kinematics if frames is None else with_tool(kinematics, *frames)
    measured = compiled.MeasuredKinematics(k)
    measured(q)
    T, J = k.flange(q)
    K = np.empty(fused.K_J + 6 * q.size)
    fused.measured_kernel(T, J, measured._T_tcp, measured._T_sensor, K)
    np.testing.assert_array_equal(K, measured.last_packed)


@pytest.mark.skipif(not BITWISE, reason="numpy's BLAS accumulates otherwise here")
def test_negative_control_the_bitwise_check_sees_one_ulp(kinematics) -> None:
    # The plain products of snapshot_kernel (no fused multiply-add) agree to rounding but not
    # bit for bit: the comparison above tells them apart. A 1e-9 rad change is caught too.
    rng = np.random.default_rng(3)
    measured = compiled.MeasuredKinematics(kinematics)
    plain_differs = 0
    for _ in range(50):
        q = LIMITS.q_min + (LIMITS.q_max - LIMITS.q_min) * rng.uniform(size=7)
        a = kinematics.compute(q)
        T, J = kinematics.flange(q)
        plain = compiled.snapshot(T, J, q, kinematics.T_flange_tcp, kinematics.T_flange_sensor)
        assert snapshot_gap(a, plain) <= TOL
        plain_differs += not identical(a, plain)
        assert identical(a, measured(q))
        assert not identical(a, measured(q + 1e-9))
    assert plain_differs > 25


def assert_identical(a: controller.StepResult, b: controller.StepResult) -> None:
    """Two results equal bit for bit, field for field, with the same types."""
    assert type(a) is type(b)
    for name in a._fields:
        x, y = getattr(a, name), getattr(b, name)
        assert type(x) is type(y), name
        if name == "state":
            for f in dataclasses.fields(controller.ControlState):
                u, v = getattr(x, f.name), getattr(y, f.name)
                assert (u is None) == (v is None), f.name
                if u is not None:
                    assert type(u) is type(v), f.name
                    np.testing.assert_array_equal(u, v, err_msg=f.name)
        elif isinstance(x, tuple) and not isinstance(x, np.ndarray):
            for u, v in zip(x, y, strict=True):
                np.testing.assert_array_equal(u, v, err_msg=name)
        else:
            np.testing.assert_array_equal(x, y, err_msg=name)


@SETTINGS
@given(data=st.data(), commanded=st.booleans())
def test_step_measured_is_step_flange(kinematics, base, data, commanded) -> None:
    params, (state, raw, kin, _, _) = data.draw(case(kinematics, base))
    measured = compiled.MeasuredKinematics(kinematics)
    km = measured(kin.q)
    K = measured.last_packed
    step_a, step_b = compiled.fused_step(params), compiled.fused_step(params)
    a_state = b_state = state
    for _ in range(3):  # each fed its own state: the packed one is carried
        T, J = kinematics.flange(a_state.q_cmd)
        a = step_a.step_flange(a_state, raw, km, params, T, J, kinematics.T_flange_tcp,
                               commanded)  # fmt: skip
        b = step_b.step_measured(b_state, raw, K, params, T, J, measured._T_tcp, commanded)
        assert_identical(a, b)
        a_state, b_state = a.state, b.state


def test_negative_control_step_measured_reads_its_buffer(kinematics, base) -> None:
    # A perturbed measured Jacobian (the feed-forward's) and TCP pose change the result: the
    # step reads K, and assert_identical sees it.
    params = replace(base, engine="compiled")
    q = np.deg2rad([0.0, 30.0, 0.0, -90.0, 0.0, 60.0, 0.0])
    measured = compiled.MeasuredKinematics(kinematics)
    km = measured(q)
    g = compensation.tool_gravity_wrench_in_sensor(km.R_base_sensor, params.tool)
    raw = Wrench(g.force + km.R_base_sensor.T @ np.array([1.0, 12.0, -0.5]), g.torque)
    state = controller.initial_state(km, q, params, raw)
    T, J = kinematics.flange(q)
    step = compiled.fused_step(params)
    good = step.step_measured(state, raw, measured.last_packed, params, T, J, measured._T_tcp)
    for where in (fused.K_J, fused.K_PTCP):
        K = measured.last_packed.copy()
        K[where] += 1e-9
        bad = compiled.fused_step(params).step_measured(state, raw, K, params, T, J,
                                                        measured._T_tcp)  # fmt: skip
        with pytest.raises(AssertionError):
            assert_identical(good, bad)


def test_unpack_builds_the_plain_objects(kinematics, base) -> None:
    # The state made past __init__ is the dataclass's: equal fields, frozen, replace() works.
    params = replace(base, engine="compiled")
    q = np.deg2rad([0.0, 30.0, 0.0, -90.0, 0.0, 60.0, 0.0])
    kin = kinematics.compute(q)
    state = controller.initial_state(kin, q, params, Wrench(np.zeros(3), np.zeros(3)))
    T, J = kinematics.flange(q)
    r = compiled.fused_step(params).step_flange(state, r_raw(kin, params), kin, params, T, J,
                                                kinematics.T_flange_tcp)  # fmt: skip
    plain = controller.ControlState(
        **{f.name: getattr(r.state, f.name) for f in dataclasses.fields(controller.ControlState)}
    )
    assert vars(plain).keys() == vars(r.state).keys()
    assert_identical(r, r._replace(state=plain))
    with pytest.raises(dataclasses.FrozenInstanceError):
        r.state.axis = 3  # type: ignore[misc]
    assert replace(r.state, axis=2).axis == 2
    assert type(r.hand_in_sensor) is Wrench and type(r.twist) is Twist
    assert r.hand_in_sensor.force is r.hand_in_sensor[0]


def r_raw(kin, params):
    g = compensation.tool_gravity_wrench_in_sensor(kin.R_base_sensor, params.tool)
    return Wrench(g.force + kin.R_base_sensor.T @ np.array([1.0, 12.0, -0.5]), g.torque)


class Collect:
    def __init__(self) -> None:
        self.ticks: list[loop.Tick] = []

    def write(self, tick: loop.Tick) -> None:
        self.ticks.append(tick)

    def close(self) -> None:
        pass


def guided_run(tool, guide_config, fast: bool, ahead: bool = True,
               calls: dict[str, int] | None = None) -> list[loop.Tick]:  # fmt: skip
    """0.3 s of a push along y through loop.run with the compiled law; ``fast`` False: the
    law without its measured kinematics (the loop then runs Kinematics.compute, as before);
    ``ahead`` False: without ``after_command`` (the law computes its command's kinematics in
    its step, as before). ``calls`` counts the law's ``Kinematics.flange`` calls by where."""
    ctx = PluginContext(tool=tool)
    robot = MockRobot(MockRobotConfig(), ctx)
    params = replace(session.control_params(guide_config, tool, LIMITS), engine="compiled")
    kinematics = session.make_kinematics(tool)

    def script(state, kin):
        g = compensation.tool_gravity_wrench_in_sensor(kin.R_base_sensor, params.tool)
        push = kin.R_base_sensor.T @ np.array([1.0, 12.0 if state.time < 0.15 else -6.0, -0.5])
        return np.concatenate([g.force + push, g.torque])

    source = ScriptedWrenchSource(ScriptedWrenchConfig(), ctx, script)
    law = loop.ControlLaw(kinematics, params)
    assert law.engine == "compiled"
    if not fast:
        law.measured_kinematics = None
    if not ahead:
        law.after_command = None  # the loop calls no after_command
    if calls is not None:
        flange, step, after = kinematics.flange, law.step, law.after_command
        where = ["loop"]

        def counted(q):
            calls[where[0]] = calls.get(where[0], 0) + 1
            return flange(q)

        def tagged(name, f):
            def g(*a):
                where[0] = name
                try:
                    return f(*a)
                finally:
                    where[0] = "loop"
            return g

        law.kinematics = copy.copy(kinematics)
        law.kinematics.flange = counted
        law.step = tagged("step", step)
        if after is not None:
            law.after_command = tagged("after", after)
    sink = Collect()
    with robot, source:
        out = loop.run(robot, source, kinematics, law, [sink],
                       lambda s: "done" if s.time >= 0.3 else None)  # fmt: skip
    assert out.ok, out.reason
    return sink.ticks


def test_the_loop_records_the_same_ticks_through_the_fast_path(tool, guide_config) -> None:
    fast = guided_run(tool, guide_config, True)
    slow = guided_run(tool, guide_config, False)
    assert len(fast) == len(slow) > 250
    # the paths taken: the fast run's snapshots are views of the kernel's buffer, the old
    # run's are compute's own arrays (a negative control: the two runs differ in what ran)
    assert all(t.kin.J_base_tcp.base is not None for t in fast)
    assert all(t.kin.J_base_tcp.base is None for t in slow)
    moved = np.linalg.norm(fast[-1].kin.p_base_tcp - fast[0].kin.p_base_tcp)
    assert moved > 1e-3  # the push moved the arm: the comparison covers motion
    for a, b in zip(fast, slow, strict=True):
        if BITWISE:
            assert identical(a.kin, b.kin)
            assert_identical(a.result, b.result)
        else:
            assert snapshot_gap(a.kin, b.kin) <= 1e-9
        np.testing.assert_array_equal(a.q_command, a.result.q_command)


@settings(max_examples=15, deadline=None, suppress_health_check=[HealthCheck.filter_too_much])
@given(data=st.data())
def test_uncompiled_step_measured_is_the_numpy_step(kinematics, base, data) -> None:
    # tick_kernel as plain Python against the specification: a divergence here is the
    # kernels', not numba's
    params, (state, raw, kin, _, kc) = data.draw(case(kinematics, base))
    measured = compiled.MeasuredKinematics(kinematics)
    km = measured(kin.q)
    T, J = kinematics.flange(state.q_cmd)
    a = controller.step(state, raw, km, params, None, kc)
    b = fused.FusedStep(fused).step_measured(state, raw, measured.last_packed, params, T, J,
                                             measured._T_tcp)  # fmt: skip
    assert_same(a, b)


def test_a_snapshot_made_elsewhere_is_packed_for_the_same_step(kinematics, base, monkeypatch) \
        -> None:  # fmt: skip
    # Under a commander that wraps the law (the tool check's HoldStill), run() computes
    # Kinematics.compute: the law packs that snapshot and runs the loop's one kernel, with
    # the result of the old path (the arrays one by one, step_flange).
    from hgcli.plugin_api import RobotState, WrenchSample

    params = replace(base, engine="compiled")
    q = np.deg2rad([0.0, 30.0, 0.0, -90.0, 0.0, 60.0, 0.0])
    kin = kinematics.compute(q)
    sample = WrenchSample(r_raw(kin, params), 0.0)
    start = RobotState(0.0, q.copy(), np.zeros(7), np.zeros(7), q_commanded=q.copy())
    new, old = loop.ControlLaw(kinematics, params), loop.ControlLaw(kinematics, params)
    old.measured_kinematics = None
    for law in (new, old):
        law.start(start, kin, sample)

    def refuse(*args, **kwargs):
        raise AssertionError("step_flange called")

    monkeypatch.setattr(new._fused, "step_flange", refuse)
    rng = np.random.default_rng(0)
    for _ in range(20):
        qm = q + rng.normal(0, 1e-4, 7)
        k = kinematics.compute(qm)
        state = RobotState(0.0, qm, np.zeros(7), np.zeros(7))
        a, b = new.step(state, k, sample), old.step(state, k, sample)
        assert_identical(a.result, b.result)
    # negative control: another snapshot (1e-9 rad away) is seen
    other = kinematics.compute(qm + 1e-9)
    a_state = new.state
    a = new.step(state, other, sample)
    new.state = a_state
    with pytest.raises(AssertionError):
        assert_identical(a.result, new.step(state, k, sample).result)
    np.testing.assert_array_equal(fused.pack_kinematics(k)[fused.K_J :], k.J_base_tcp.ravel())


# -- compiled.Unpacker, compiled.TickStep, the snapshot's slices, loop._norm -----------------


def kernel_output(n: int, seed: int, has_ff: bool, rotating: bool) -> np.ndarray:
    """A step kernel's output of random values, its integer fields integers."""
    rng = np.random.default_rng(seed)
    out = rng.normal(size=fused.unpack_sizes(n)[0])
    r = fused.unpack_sizes(n)[1]
    out[fused.S_AXIS] = rng.integers(-1, 3)
    out[fused.S_ROT] = rng.integers(0, 3)
    out[fused.S_HASFF] = float(has_ff)
    out[fused.S_PEND : fused.S_PEND + 2] = rng.integers(-1, 50, 2)
    out[fused.S_PENDROT : fused.S_PENDROT + 2] = rng.integers(0, 50, 2)
    out[r + fused.R_ROTATING] = float(rotating)
    return out


def previous_state(n: int, with_rest: bool) -> controller.ControlState:
    z = np.zeros(n)
    return controller.ControlState(z, np.zeros(3), np.eye(3), np.zeros(6),
                                   q_rest=np.arange(n, dtype=float) if with_rest else None)


@settings(max_examples=200, deadline=None)
@given(n=st.integers(6, 9), seed=st.integers(0, 2**32 - 1), has_ff=st.booleans(),
       rotating=st.booleans(), with_rest=st.booleans())  # fmt: skip
def test_unpacker_is_unpack(n, seed, has_ff, rotating, with_rest) -> None:
    out = kernel_output(n, seed, has_ff, rotating)
    previous = previous_state(n, with_rest)
    a, b = fused.unpack(out, n, previous), compiled.Unpacker(n)(out, previous)
    assert_identical(a, b)
    assert list(vars(a.state)) == list(vars(b.state))  # the same fields, in the same order
    assert b.state.q_rest is previous.q_rest
    for f in ("q_cmd", "p_ref", "R_ref", "twist", "q_sent"):  # views of out, as unpack's
        assert getattr(b.state, f).base is out
    assert b.q_command is b.state.q_sent and b.hand_in_sensor.force.base is out
    for x, y in zip(a[6:], b[6:], strict=True):  # the scalars: the same Python types
        assert type(x) is type(y) and x == y


def test_negative_control_unpacker_sees_each_field() -> None:
    # a change of any one value of the output shows in the comparison (state or results)
    n = 7
    out = kernel_output(n, 1, True, True)
    previous = previous_state(n, True)
    good = fused.unpack(out, n, previous)
    unpack = compiled.Unpacker(n)
    skip = {fused.S_HASREST, fused.S_HASSENT, *range(fused.S_FIXED + n, fused.S_FIXED + 2 * n)}
    for i in range(out.size):  # q_rest comes from the previous state; the flags are not read
        if i in skip:
            continue
        bad = out.copy()
        if i == fused.S_ROT:
            bad[i] = (bad[i] + 1) % 3
        elif i in (fused.S_HASFF, fused.unpack_sizes(n)[1] + fused.R_ROTATING):  # flags: off
            bad[i] = 0.0
        else:
            bad[i] += 1.0
        with pytest.raises(AssertionError):
            assert_identical(good, unpack(bad, previous))


@SETTINGS
@given(data=st.data(), commanded=st.booleans())
def test_tick_step_is_fused_step(kinematics, base, data, commanded) -> None:
    # compiled.TickStep (fast unpack, the entry point called directly) against the plain
    # FusedStep over the same compiled kernels, the state carried three ticks
    params, (state, raw, kin, _, _) = data.draw(case(kinematics, base))
    measured = compiled.MeasuredKinematics(kinematics)
    measured(kin.q)
    K = measured.last_packed
    plain, fast = fused.FusedStep(compiled.kernels()), compiled.fused_step(params)
    assert type(fast) is compiled.TickStep
    a_state = b_state = state
    for _ in range(3):
        T, J = kinematics.flange(a_state.q_cmd)
        a = plain.step_measured(a_state, raw, K, params, T, J, measured._T_tcp, commanded)
        b = fast.step_measured(b_state, raw, K, params, T, J, measured._T_tcp, commanded)
        assert_identical(a, b)
        a_state, b_state = a.state, b.state
    # negative control: a state not the one returned is packed afresh, and a changed one shows
    other = replace(b_state, p_ref=b_state.p_ref + 1e-6)
    T, J = kinematics.flange(a_state.q_cmd)
    a = plain.step_measured(a_state, raw, K, params, T, J, measured._T_tcp, commanded)
    b = fast.step_measured(other, raw, K, params, T, J, measured._T_tcp, commanded)
    with pytest.raises(AssertionError):
        assert_identical(a, b)


@SETTINGS
@given(q=joints)
def test_measured_snapshot_is_snapshot_of(kinematics, q) -> None:
    measured = compiled.MeasuredKinematics(kinematics)
    s = measured(q)
    t = compiled._snapshot_of(s.q, measured.last_packed, q.size)
    assert list(vars(s)) == list(vars(t)) and type(s) is type(t)
    assert identical(s, t)
    u = compiled._snapshot_of(s.q, measured.last_packed + 1e-12, q.size)  # negative control
    assert not identical(s, u)


@SETTINGS
@given(x=st.lists(st.floats(-1e100, 1e100) | st.sampled_from([np.nan, np.inf, -np.inf]),
                  min_size=0, max_size=8))  # fmt: skip
def test_loop_norm_is_numpy_norm(x) -> None:
    v = np.array(x, dtype=float)
    a, b = float(np.linalg.norm(v)), loop._norm(v)
    assert type(b) is float
    assert a == b or (np.isnan(a) and np.isnan(b))
    assert loop._norm(list(x)) == a or np.isnan(a)  # not an array: numpy's own
    if v.size and np.isfinite(a) and a > 0:  # negative control: a changed vector shows
        assert loop._norm(2 * v) != a


def test_the_command_kinematics_computed_after_sending_are_the_same(tool, guide_config) -> None:
    # ControlLaw.after_command (the loop calls it once the command is sent) computes the next
    # step's flange kinematics: the run records the same ticks, bit for bit, as the law that
    # computes them in its step; the counts show which path each run took (negative control)
    ahead_calls: dict[str, int] = {}
    inline_calls: dict[str, int] = {}
    ahead = guided_run(tool, guide_config, True, True, ahead_calls)
    inline = guided_run(tool, guide_config, True, False, inline_calls)
    assert len(ahead) == len(inline) > 250
    assert ahead_calls.get("step", 0) <= 1 and ahead_calls["after"] >= len(ahead)
    assert inline_calls["step"] == len(inline) and "after" not in inline_calls
    for a, b in zip(ahead, inline, strict=True):
        assert identical(a.kin, b.kin)
        assert_identical(a.result, b.result)
        np.testing.assert_array_equal(a.q_command, b.q_command)


def test_after_command_is_not_used_for_another_state(kinematics, base) -> None:
    # kinematics computed ahead for one state are not used once the law's state is another:
    # the step then computes them at its own q_cmd (the result is the plain step's)
    from hgcli.plugin_api import RobotState, WrenchSample

    params = replace(base, engine="compiled")
    q = np.deg2rad([0.0, 30.0, 0.0, -90.0, 0.0, 60.0, 0.0])
    kin = kinematics.compute(q)
    sample = WrenchSample(r_raw(kin, params), 0.0)
    zeros = np.zeros(7)
    state = RobotState(0.0, q.copy(), zeros, zeros, q_commanded=q.copy())
    a, b = loop.ControlLaw(kinematics, params), loop.ControlLaw(kinematics, params)
    for law in (a, b):
        law.start(state, kin, sample)
        law.step(state, law.measured_kinematics(q), sample)
    a.after_command()
    moved = replace(a.state, q_cmd=a.state.q_cmd + 1e-3)
    a.state = b.state = moved
    ra = a.step(state, a.measured_kinematics(q), sample).result
    rb = b.step(state, b.measured_kinematics(q), sample).result
    assert_identical(ra, rb)
    # negative control: the stale kinematics, used, give another result
    c = loop.ControlLaw(kinematics, params)
    c.start(state, kin, sample)
    c.step(state, c.measured_kinematics(q), sample)
    c.after_command()
    stale = c._next_flange
    c.state = moved
    c._next_flange = (moved.q_cmd, stale[1])
    rc = c.step(state, c.measured_kinematics(q), sample).result
    with pytest.raises(AssertionError):
        assert_identical(rb, rc)
