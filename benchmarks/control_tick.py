"""The control tick, wrench in -> joint command out, broken down by stage.

Measures each stage on realistic inputs (the paper pose, a 12 N push along y) many times and
prints median and tail latencies in microseconds, then the whole tick as the loop runs it
(kinematics at the measured and at the commanded joints, then the control step), for the numpy
engine and the compiled one side by side in one run, and what the compiled tick is made of:
with the measured kinematics as ``loop.run`` computed them before (``Kinematics.compute``) and
as it does now for the compiled engine (``compiled.MeasuredKinematics``). ``loop.run`` now
computes the watchdog's TCP of the command and the next step's command kinematics once the
command is sent (``ControlLaw.after_command``): the rows "run() now" give the read -> command
time and, apart, the period's whole work (that time + the work after the command).

Run: ``.venv/bin/python benchmarks/control_tick.py [--ticks 20000]``.
"""

from __future__ import annotations

import argparse
import time
from collections.abc import Callable
from dataclasses import replace
from pathlib import Path

import numpy as np

from hgcli import session
from hgcli.core import admittance, compensation, controller, ik
from hgcli.core.spatial import Wrench, log_so3
from hgcli.robot_model import read_limits

ROOT = Path(__file__).resolve().parent.parent


def timed(fn: Callable[[], object], n: int) -> np.ndarray:
    out = np.empty(n)
    for i in range(n):
        t0 = time.perf_counter_ns()
        fn()
        out[i] = time.perf_counter_ns() - t0
    return out / 1e3


def row(name: str, us: np.ndarray) -> str:
    return (
        f"| {name} | {np.median(us):.1f} | {np.percentile(us, 99):.1f} | "
        f"{np.percentile(us, 99.9):.1f} | {us.max():.1f} |"
    )


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--ticks", type=int, default=20000)
    args = ap.parse_args(argv)
    n = args.ticks
    tool = session.load_tool("default")
    cfg = session.load_guide_config(ROOT / "configs" / "guide.toml")
    params = session.control_params(cfg, tool, read_limits())
    if params.engine == "compiled":  # wait for its loading thread: nothing else runs meanwhile
        from hgcli import compiled

        compiled.kernels()
    kinematics = session.make_kinematics(tool)
    q = np.deg2rad([0.0, 30.0, 0.0, -90.0, 0.0, 60.0, 0.0])
    kin = kinematics.compute(q)
    g = compensation.tool_gravity_wrench_in_sensor(kin.R_base_sensor, params.tool)
    raw = Wrench(g.force + kin.R_base_sensor.T @ np.array([1.0, 12.0, -0.5]), g.torque)
    state = controller.initial_state(kin, q, params, raw)
    hand = compensation.hand_wrench_in_sensor(raw, kin.R_base_sensor, params.tool)
    f_base = kin.R_base_sensor @ hand.force
    twist = np.array([0.0, 0.05, 0.0, 0.0, 0.0, 0.0])
    stiffness = np.full(q.shape, cfg.hold.joint_stiffness)  # timed even with the feed-forward off

    stages = {
        "kinematics (FK + Jacobian, Pinocchio)": lambda: kinematics.compute(q),
        "gravity compensation, eq. (1)-(6)": lambda: compensation.hand_wrench_in_sensor(
            raw, kin.R_base_sensor, params.tool
        ),
        "motion groups, eq. (4), (7)-(11)": lambda: controller.select_motion(
            f_base,
            hand.torque,
            kin.R_base_sensor,
            params.groups,
            state,
            params.dt,
            params.admittance.rotation.threshold,
        ),
        "admittance, eq. (18)-(19)": lambda: admittance.deadband_velocity(
            f_base, params.admittance.translation.threshold, params.admittance.translation.damping
        ),
        "pose hold error (log SO(3))": lambda: log_so3(state.R_ref @ kin.R_base_tcp.T),
        "Jacobian mapping, eq. (21) (SVD, damped)": lambda: ik.damped_pseudo_inverse(
            kin.J_base_tcp, twist
        ),
        "limits (speed, joint range, singularity)": lambda: (
            ik.speed_scale(twist[:7] if len(twist) >= 7 else np.ones(7), params.ik.qdot_max),
            ik.limit_margin_scale(q, np.ones(7), params.ik.q_min, params.ik.q_max, 0.17, 0.03),
        ),
        "deflection feed-forward": lambda: controller.deflection(kin, raw.as_array(), stiffness),
        "control step (all of the above but kinematics)": lambda: controller.step(
            state, raw, kin, params, None, kin
        ),
    }
    for fn in stages.values():  # warm up
        for _ in range(200):
            fn()
    print("| stage | median [us] | p99 [us] | p99.9 [us] | max [us] |")
    print("|---|---|---|---|---|")
    for name, fn in stages.items():
        print(row(name, timed(fn, n)))

    print()
    engines(kinematics, params, raw, q, n)
    return 0


def engines(kinematics, params, raw: Wrench, q: np.ndarray, n: int) -> None:
    """The numpy and the compiled engine side by side, in alternating blocks of one run (so
    that both see the same load), each tick as the loop runs it: kinematics at the measured
    joints (``Kinematics.compute``, the loop's), then the control law's step (kinematics at
    the command and the step: ``loop.ControlLaw.step``)."""
    from hgcli import compiled, loop
    from hgcli.plugin_api import RobotState, WrenchSample

    laws = {
        "numpy": loop.ControlLaw(kinematics, replace(params, engine="numpy")),
        "compiled": loop.ControlLaw(kinematics, replace(params, engine="compiled")),
        "compiled now": loop.ControlLaw(kinematics, replace(params, engine="compiled")),
        "compiled ahead": loop.ControlLaw(kinematics, replace(params, engine="compiled")),
    }
    # the law as it ran before: the snapshot's arrays passed one by one (step_flange)
    laws["compiled"].measured_kinematics = None
    zeros = np.zeros(q.size)
    sample = WrenchSample(raw, 0.0)
    rng = np.random.default_rng(0)
    for law in laws.values():
        law.start(RobotState(0.0, q.copy(), zeros, zeros, q_commanded=q.copy()),
                  kinematics.compute(q), sample)  # fmt: skip
    T_ft, T_fs = kinematics.T_flange_tcp, kinematics.T_flange_sensor

    def fused_kinematics(qm: np.ndarray) -> object:
        T, J = kinematics.flange(qm)
        return compiled.snapshot(T, J, qm, T_ft, T_fs)

    # (engine, the law, the measured kinematics, what the loop does after the step): the first
    # three are the rows measured before the loop computed the compiled engine's measured
    # kinematics with compiled.MeasuredKinematics ("compiled": Kinematics.compute, as run()
    # did; "fused too": compiled.snapshot, never wired in); the last two are what run() does
    # now, the last with the watchdog's TCP position of the command (its following error)
    fast = laws["compiled now"].measured_kinematics
    ahead_law = laws["compiled ahead"]
    ahead_kin = ahead_law.measured_kinematics

    def after_sending(q_sent: np.ndarray) -> None:  # what run() does once the command is sent
        ahead_kin.tcp_position(q_sent)
        ahead_law.after_command()

    # (the law, the measured kinematics, what the loop does after the step within the tick,
    # what it does once the command is sent): the rows "run() at 14:59" are loop.run before
    # the command's kinematics and the watchdog's TCP moved after the command
    variants = {
        "numpy": (laws["numpy"], kinematics.compute, None, None),
        "compiled": (laws["compiled"], kinematics.compute, None, None),
        "compiled, measured kinematics fused too": (
            laws["compiled"], fused_kinematics, None, None),
        "compiled, run() at 14:59 (MeasuredKinematics, step_measured)": (
            laws["compiled now"], fast, None, None),
        "compiled, run() at 14:59, + the watchdog's TCP of the command": (
            laws["compiled now"], fast, fast.tcp_position, None),
        "numpy, + the watchdog's TCP of the command (Kinematics.compute)": (
            laws["numpy"], kinematics.compute, kinematics.compute, None),
        NOW: (ahead_law, ahead_kin, None, after_sending),
    }  # fmt: skip
    tick_us: dict[str, list[float]] = {name: [] for name in variants}
    step_us: dict[str, list[float]] = {name: [] for name in variants}
    cpu_us: dict[str, list[float]] = {name: [] for name in variants}
    period_us: list[float] = []
    period_cpu_us: list[float] = []
    block = 500
    for _ in range(max(1, n // block)):
        for name, (law, measured, after, sent) in variants.items():
            for _ in range(block):
                qm = q + rng.normal(0, 1e-5, q.size)
                state = RobotState(0.0, qm, zeros, zeros)
                c0 = time.thread_time_ns()
                t0 = time.perf_counter_ns()
                k = measured(qm)
                t1 = time.perf_counter_ns()
                command = law.step(state, k, sample)
                if after is not None:
                    after(command.q)
                t2 = time.perf_counter_ns()
                c1 = time.thread_time_ns()
                tick_us[name].append((t2 - t0) / 1e3)
                step_us[name].append((t2 - t1) / 1e3)
                cpu_us[name].append((c1 - c0) / 1e3)
                if sent is not None:
                    sent(command.q)
                    t3 = time.perf_counter_ns()
                    c3 = time.thread_time_ns()
                    period_us.append((t3 - t0) / 1e3)
                    period_cpu_us.append((c3 - c0) / 1e3)
    print("| engine | part | median [us] | p99 [us] | p99.9 [us] | max [us] |")
    print("|---|---|---|---|---|---|")
    for name in variants:
        if name in ("numpy", "compiled") or "14:59 (" in name or name == NOW:
            print(row(f"{name} | control law (kinematics at the command + step)"
                      if name != NOW else f"{name} | control law (step; command kinematics "
                      "computed after the previous command)", np.array(step_us[name])))  # fmt: skip
        tick = "read -> command" if name == NOW else "whole tick"
        print(row(f"{name} | **{tick}** (kinematics at the measured joints + control law)",
                  np.array(tick_us[name])))  # fmt: skip
        print(row(f"{name} | {tick}, this thread's CPU time (no time preempted)",
                  np.array(cpu_us[name])))  # fmt: skip
    print(row(f"{NOW} | **the period's work** (read -> command + after it: the watchdog's TCP, "
              "the next command's kinematics)", np.array(period_us)))  # fmt: skip
    print(row(f"{NOW} | the period's work, this thread's CPU time", np.array(period_cpu_us)))
    # what the compiled tick is made of
    kernel = compiled.fused_step(replace(params, engine="compiled"))
    st = laws["compiled"].state
    carried = Carried(kinematics, params, raw, q, st)
    kin = kinematics.compute(q)
    T, J = kinematics.flange(q)
    parts = {
        "Kinematics.compute (Pinocchio + numpy, the loop's)": lambda: kinematics.compute(q),
        "Kinematics.flange (Pinocchio: pose and Jacobian)": lambda: kinematics.flange(q),
        "compiled snapshot from the flange (compiled.snapshot)": lambda: compiled.snapshot(
            T, J, q, kinematics.T_flange_tcp, kinematics.T_flange_sensor
        ),
        "compiled step from the flange kinematics (step_flange)": lambda: kernel.step_flange(
            st, raw, kin, params, T, J, kinematics.T_flange_tcp
        ),
        "MeasuredKinematics (Kinematics.flange + measured_kernel: run()'s now)": lambda: fast(q),
        "MeasuredKinematics.tcp_position (the watchdog's, run()'s now)": lambda: fast.tcp_position(
            q
        ),
        "step_measured, state carried as in the loop (run()'s step now: compiled.TickStep)": (
            carried.step
        ),
        "FusedStep.step_measured, state carried (run()'s step at 14:59)": carried.plain_step,
        "  of which the kernel (tick_kernel's entry point, no Python)": carried.kernel,
        "  of which unpack (fused.unpack: the StepResult of the kernel's output, at 14:59)": (
            carried.unpack
        ),
        "  of which compiled.Unpacker (the same StepResult, run()'s now)": carried.unpacker,
        "  the kernel at the whole-tick rows' last state (commanded joints drifted)": (
            carried.at(laws["compiled now"], kinematics)
        ),
    }
    print()
    print("| compiled tick, by part | median [us] | p99 [us] | p99.9 [us] | max [us] |")
    print("|---|---|---|---|---|")
    # in alternating blocks, as the engines above: each part sees the same (shared) load
    for fn in parts.values():
        for _ in range(200):
            fn()
    part_us: dict[str, list[np.ndarray]] = {name: [] for name in parts}
    for _ in range(max(1, n // block)):
        for name, fn in parts.items():
            part_us[name].append(timed(fn, block))
    for name in parts:
        print(row(name, np.concatenate(part_us[name])))
    now = "compiled, run() at 14:59 (MeasuredKinematics, step_measured)"
    now_ratio = np.median(tick_us[now]) / np.median(tick_us["numpy"])
    ratio = np.median(tick_us["compiled"]) / np.median(tick_us["numpy"])
    step_ratio = np.median(step_us["compiled"]) / np.median(step_us["numpy"])
    fully = np.median(tick_us["compiled, measured kinematics fused too"])
    cpu_ratio = np.median(cpu_us["compiled"]) / np.median(cpu_us["numpy"])
    print()
    print(
        f"- compiled / numpy, median whole tick: **{ratio:.2f}** "
        f"({np.median(tick_us['compiled']):.1f} / {np.median(tick_us['numpy']):.1f} us); "
        f"control law alone: **{step_ratio:.2f}**; with the measured kinematics fused too "
        f"(not wired into the loop): {fully:.1f} us; CPU time, whole tick: **{cpu_ratio:.2f}**"
    )
    print(
        f"- as run() computed the compiled tick at 14:59: {np.median(tick_us[now]):.1f} us "
        f"median, p99.9 {np.percentile(tick_us[now], 99.9):.1f} us; compiled / numpy: "
        f"**{now_ratio:.2f}**"
    )
    print(
        f"- as run() computes it now: read -> command {np.median(tick_us[NOW]):.1f} us median, "
        f"p99.9 {np.percentile(tick_us[NOW], 99.9):.1f} us (compiled / numpy "
        f"**{np.median(tick_us[NOW]) / np.median(tick_us['numpy']):.2f}**); the period's work "
        f"{np.median(period_us):.1f} us median, p99.9 {np.percentile(period_us, 99.9):.1f} us"
    )
    print(
        "- wall time includes the time the thread waited for a core (the machine is shared); "
        "CPU time (`time.thread_time_ns`, itself a system call of about 1 us) leaves it out"
    )


NOW = "compiled, run() now (command kinematics and watchdog's TCP after the command)"


class Carried:
    """``FusedStep.step_measured`` as the loop calls it, the state carried from call to call
    (its packed form reused; the benchmark's fixed-state row packs it every call), and its two
    parts: the kernel (entry point) and ``unpack``."""

    def __init__(self, kinematics, params, raw: Wrench, q: np.ndarray, state) -> None:
        from hgcli import compiled
        from hgcli.core import fused

        self.params = replace(params, engine="compiled")
        self.fused = compiled.fused_step(self.params)
        self.measured = compiled.MeasuredKinematics(kinematics)
        self.measured(q)
        self.K = self.measured.last_packed
        self.T, self.J = kinematics.flange(q)
        self.T_tcp = np.array(kinematics.T_flange_tcp, dtype=float)
        self.raw, self.state, self.fused_module = raw, state, fused
        self.entry = compiled.kernels().entry_point("tick_kernel")
        P, S, self.n = self.fused._packed(state, self.params, False)
        W = np.concatenate([raw.force, raw.torque])
        self.args = (fused.TICK_STEP, P, S, W, self.K, self.T, self.J, self.T_tcp, self.T_tcp)
        self.out = np.empty(fused.unpack_sizes(self.n)[0])
        self.entry(*self.args, self.out)
        self.plain = fused.FusedStep(compiled.kernels())
        self.plain_state = state
        self.unpack_fast = compiled.Unpacker(self.n)

    def step(self) -> None:
        r = self.fused.step_measured(self.state, self.raw, self.K, self.params, self.T, self.J,
                                     self.T_tcp)  # fmt: skip
        self.state = r.state

    def plain_step(self) -> None:
        r = self.plain.step_measured(self.plain_state, self.raw, self.K, self.params, self.T,
                                     self.J, self.T_tcp)  # fmt: skip
        self.plain_state = r.state

    def unpacker(self) -> None:
        self.unpack_fast(self.out, self.state)

    def kernel(self) -> None:
        self.entry(*self.args, self.out)

    def unpack(self) -> None:
        self.fused_module.unpack(self.out, self.n, self.state)

    def at(self, law, kinematics) -> Callable[[], None]:
        """The kernel call at ``law``'s state (the whole-tick rows pushed its command far from
        the measured joints): the Jacobi SVD's sweeps, which depend on the Jacobian, and all."""
        _, S, _ = law._fused._packed(law.state, law.params, False)
        T, J = kinematics.flange(law.state.q_cmd)
        args = (*self.args[:2], S.copy(), self.args[3], self.K, T, J, self.T_tcp, self.T_tcp)
        out = np.empty_like(self.out)
        return lambda: self.entry(*args, out)


if __name__ == "__main__":
    raise SystemExit(main())
