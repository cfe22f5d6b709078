"""FRI answer latency on loopback: the `iiwa` driver with the full control step vs `hg fri-sim`.

The simulated controller runs as its own process (``hg fri-sim``, MuJoCo, the `sim` robot's
ideal profile (``--profile``) and a simulated operator by default) and sends every
``--send-period`` ms; this process runs ``hg guide``'s loop (``hgcli.guiding.run_guide``: robot
`iiwa`, wrench `joint-torque`, recording) for ``--duration`` seconds of controller time.
Reported:

- client answer latency: from the arrival of a monitoring message in the kernel (its
  ``SO_TIMESTAMPNS`` stamp, so the time until the process wakes up counts) to the hand-over of
  the answer to ``sendto``, with the full control step in between: p50, p99, p99.9, max, and
  late answers (longer than one send period); also from the return of the receive call;
- the controller's view: answers later than one command period, missed command cycles,
  round-trip time (its ``sendto`` to the kernel's arrival stamp of the answer);
- the FRI client's own cost without the control step and without sockets (``read`` +
  ``command`` on a recorded datagram).

- Python's garbage collections from the guiding run's first tick on (the start-up's are only
  counted): how many of each generation and how long they
  took (``gc.callbacks``); ``--gc automatic`` runs the collector as Python does by default
  (at allocations, wherever the loop is) instead of the driver's idle-time collection
  (:func:`hg_iiwa.realtime.idle_collection`), for comparison.

The controller measures only (``abort_on_quality = false``): it reports EXCELLENT whatever the
client does and counts the commanding cycles its quality policy would have rated below GOOD,
so that one run gives the whole distribution.

Usage (from the repository root):
    .venv/bin/python benchmarks/fri_latency.py                       # 5 ms, 60 s
    .venv/bin/python benchmarks/fri_latency.py --send-period 1 --realtime-priority 50
    .venv/bin/python benchmarks/fri_latency.py --duration 20 --json out.json
"""

from __future__ import annotations

import argparse
import gc
import json
import os
import signal
import socket
import subprocess
import sys
import tempfile
import time
from pathlib import Path
from typing import Any

import numpy as np
from hg_iiwa.codec import Framing, encode_monitoring
from hg_iiwa.driver import IiwaDriver
from hg_iiwa.messages import (
    ClientCommandMode,
    ControlMode,
    IpoData,
    Monitoring,
    OverlayType,
    Quality,
    SessionState,
)
from hg_iiwa.transport import Datagram

from hgcli import session
from hgcli.api import PluginContext
from hgcli.cli.common import default_guide_config
from hgcli.guiding import GuideRequest, run_guide


class GcPauses:
    """A ``gc.callbacks`` entry: the duration of every collection, by generation, from the
    guiding run's first tick on (it is also the run's sink: its first ``write`` clears what was
    counted before, the start-up's collections: numba's import, the session's full collection
    before the robot opens; :attr:`startup` keeps their count)."""

    def __init__(self) -> None:
        self.durations: dict[int, list[float]] = {0: [], 1: [], 2: []}
        self.startup: dict[int, int] | None = None
        self._start = 0.0

    def write(self, tick: object) -> None:
        if self.startup is None:
            self.startup = {g: len(d) for g, d in self.durations.items()}
            for d in self.durations.values():
                d.clear()

    def close(self) -> None:
        pass

    def __call__(self, phase: str, info: dict[str, int]) -> None:
        if phase == "start":
            self._start = time.perf_counter()
        else:
            self.durations[info["generation"]].append(time.perf_counter() - self._start)

    def summary(self) -> dict[str, Any]:
        out = {}
        for g, d in self.durations.items():
            a = np.array(d or [0.0]) * 1e6
            out[str(g)] = {"count": len(d), "median_us": float(np.median(a)),
                           "max_us": float(a.max())}
        return {"generations": out, "before_the_first_tick": self.startup}


def free_port() -> int:
    with socket.socket(socket.AF_INET, socket.SOCK_DGRAM) as s:
        s.bind(("127.0.0.1", 0))
        return s.getsockname()[1]


class _Replay:
    """A transport that returns one datagram forever and swallows answers."""

    def __init__(self, datagrams: list[bytes]) -> None:
        self.datagrams = datagrams
        self.i = 0
        self.peer = ("127.0.0.1", 30200)
        self.foreign = 0
        self.received = 0
        self.last_foreign = None

    def open(self) -> tuple[str, int]:
        return ("127.0.0.1", 30200)

    def close(self) -> None:
        pass

    @property
    def address(self) -> tuple[str, int]:
        return ("127.0.0.1", 30200)

    def receive(self, timeout_s: float) -> Datagram | None:
        if timeout_s == 0.0:
            return None  # nothing else queued
        d = self.datagrams[min(self.i, len(self.datagrams) - 1)]
        self.i += 1
        now = time.time_ns()
        return Datagram(d, now, now)

    def send(self, datagram: bytes) -> int:
        return time.time_ns()


def client_overhead_us(ticks: int = 20000) -> dict[str, float]:
    """read() + command() of the driver on recorded datagrams: no socket, no control step."""
    q = np.deg2rad([0.0, 30.0, 0.0, -90.0, 0.0, 60.0, 0.0])

    def message(seq: int, state: SessionState) -> bytes:
        ipo = IpoData(q, ClientCommandMode.POSITION, OverlayType.JOINT, 1.0)
        return encode_monitoring(Monitoring(
            sequence=seq, reflected_sequence=seq, session_state=state, quality=Quality.EXCELLENT,
            send_period_ms=1, receive_multiplier=1, control_mode=ControlMode.POSITION_CONTROLMODE,
            q_measured=q, tau_measured=q, q_commanded=q, tau_commanded=q, tau_external=q,
            timestamp=divmod(seq * 1_000_000, 1_000_000_000), ipo=ipo), Framing.RAW)

    datagrams = [message(0, SessionState.COMMANDING_WAIT)]
    # more than the ticks: the keep-alive answers some between open() and the first read()
    datagrams += [message(i, SessionState.COMMANDING_ACTIVE) for i in range(1, 2 * ticks + 2)]
    ctx = PluginContext(tool=session.load_tool("default"), period=0.001)
    drv = IiwaDriver.from_options({}, ctx)
    drv._transport = _Replay(datagrams)  # type: ignore[assignment]
    with drv:
        drv._keeper.stop()  # the replay never waits: the keep-alive would answer it all
        durations = np.empty(ticks)
        for i in range(ticks):
            t = time.perf_counter()
            s = drv.read()
            drv.command(s.q_commanded)
            durations[i] = time.perf_counter() - t
        drv._active = False  # no controller behind the replay to end the overlay at close
    d = durations * 1e6
    return {"p50": float(np.median(d)), "p99": float(np.percentile(d, 99)),
            "p99.9": float(np.percentile(d, 99.9)), "max": float(d.max())}


def main(argv: list[str] | None = None) -> int:
    p = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    p.add_argument("--send-period", type=int, default=5, help="[ms]")
    p.add_argument("--duration", type=float, default=60.0, help="controller time [s]")
    p.add_argument("--operator", default="back-and-forth", help="scenario of hg fri-sim")
    p.add_argument("--backend", default="mujoco", choices=["mujoco", "kinematic"])
    p.add_argument("--profile", default="ideal", choices=["ideal", "realistic"],
                   help="the `sim` robot behind the mujoco backend")
    p.add_argument("--realtime-priority", type=int, default=None,
                   help="SCHED_FIFO priority of both processes (needs CAP_SYS_NICE)")
    p.add_argument("--busy-poll-us", type=float, default=0.0,
                   help="[us] the iiwa driver's busy_poll_us: spin on the socket this long "
                   "either side of the next datagram's expected arrival (0: off, as shipped)")
    p.add_argument("--gc", choices=["idle", "automatic"], default="idle",
                   help="idle: the driver collects garbage before it waits (as shipped); "
                   "automatic: Python's collector at allocations")
    p.add_argument("--max-hand-torque", type=float, default=None,
                   help="[N m] the collision watchdog's torque bound (default the config's, "
                   "20): on a loaded machine the late answers shake the joint-torque estimate "
                   "past it and end the run")
    p.add_argument("--engine", choices=["compiled", "numpy"], default=None,
                   help="the control step's engine (default the guide config's, compiled)")
    p.add_argument("--out", type=Path, default=None, help="run folder (default: temporary)")
    p.add_argument("--json", type=Path, default=None, help="write the numbers here")
    args = p.parse_args(argv)

    root = Path(__file__).resolve().parent.parent
    out = args.out or Path(tempfile.mkdtemp(prefix="fri-latency-"))
    out.mkdir(parents=True, exist_ok=True)
    sim_port, client_port = free_port(), free_port()
    sim_cfg = out / "fri-sim.toml"
    sim_cfg.write_text("abort_on_quality = false\noverlay_start_s = 0.2\n"
                       f"overlay_duration_s = {args.duration + 30.0}\n", encoding="utf-8")
    stats_path = out / "fri-sim-stats.json"
    cmd = [sys.executable, "-m", "hgcli.cli.main", "fri-sim", "--config", str(sim_cfg),
           "--port", str(sim_port), "--client-port", str(client_port),
           "--send-period", str(args.send_period), "--backend", args.backend,
           "--stats-json", str(stats_path)]
    if args.backend == "mujoco":
        robot_cfg = out / "sim-robot.toml"
        robot_cfg.write_text(f'profile = "{args.profile}"\n', encoding="utf-8")
        cmd += ["--operator", args.operator, "--sim-config", str(robot_cfg)]
    if args.realtime_priority is not None:
        cmd += ["--realtime-priority", str(args.realtime_priority)]
    sim = subprocess.Popen(cmd, cwd=root, stdout=subprocess.PIPE, stderr=subprocess.STDOUT,
                           text=True)
    rate = 1000.0 / args.send_period
    options: dict[str, Any] = {"controller_port": sim_port, "client_port": client_port,
                               "client_host": "127.0.0.1", "connect_timeout_s": 30.0}
    if args.realtime_priority is not None:
        options["realtime_priority"] = args.realtime_priority
    if args.busy_poll_us:
        options["busy_poll_us"] = args.busy_poll_us
    guide_overrides: dict[str, Any] = {"rate_hz": rate}
    if args.engine is not None:
        guide_overrides["engine"] = args.engine
    if args.max_hand_torque is not None:
        guide_overrides["watchdog"] = {"max_hand_torque": args.max_hand_torque}
    req = GuideRequest(
        robot="iiwa", wrench="joint-torque", tool=session.load_tool("default"),
        guide=session.load_guide_config(default_guide_config("joint-torque"), guide_overrides),
        out=out / "guide", duration=args.duration, robot_options=options,
        tool_check=args.backend == "mujoco")  # the kinematic robot reports no tool weight
    req.out.mkdir(exist_ok=True)
    if args.gc == "automatic":
        import contextlib

        from hg_iiwa import realtime

        realtime.idle_collection = contextlib.nullcontext  # type: ignore[assignment]
    pauses = GcPauses()
    req.extra_sinks.append(pauses)
    gc.callbacks.append(pauses)
    try:
        summary = run_guide(req)
    finally:
        gc.callbacks.remove(pauses)
        if sim.poll() is None:
            os.kill(sim.pid, signal.SIGINT)  # the simulator writes its statistics and ends
        log = sim.communicate(timeout=30)[0]
    controller = json.loads(stats_path.read_text()) if stats_path.exists() else {}
    robot = summary["status"]["robot"]
    result = {
        "send_period_ms": args.send_period, "duration_s": summary["duration_s"],
        "ticks": summary["ticks"], "ended": summary["reason"],
        "realtime_priority": args.realtime_priority, "busy_poll_us": args.busy_poll_us,
        "backend": args.backend,
        "engine": req.guide.engine,
        "operator": args.operator if args.backend == "mujoco" else None,
        "client_answer_latency_us": robot["answer_latency_us"],
        "client_processing_latency_us": robot["processing_latency_us"],
        "client_late_answers": robot["late_answers"],
        "client_late_fraction": robot["late_fraction"],
        "client_superseded": robot["superseded"],
        "tick_compute_median_us": summary["tick_compute_median_us"],
        "tick_compute_p99_us": summary["tick_compute_p99_us"],
        "controller": {
            **{k: controller.get(k) for k in ("commands", "on_time", "late", "unmatched",
                                              "max_gap_cycles", "overruns",
                                              "answer_latency_us", "unanswered_commanding",
                                              "end_speeds_deg_s")},
            # up to the last answer: the silence after the client stopped is not counted
            **controller.get("at_last_answer", {})},
        "gc": {"mode": args.gc, **pauses.summary()},
        "load_average_1min": os.getloadavg()[0],
        "client_overhead_us": client_overhead_us(),
        "path_length_mm": summary["path_length_mm"],
    }
    lat = result["client_answer_latency_us"]
    c = result["controller"]
    print(f"FRI loopback, send period {args.send_period} ms, {result['duration_s']:.1f} s, "
          f"{result['ticks']} ticks, real-time priority {args.realtime_priority}, "
          f"busy poll {args.busy_poll_us:g} us, "
          f"engine {result['engine']}, "
          f"robot {args.backend}" + (f" ({args.operator})" if args.backend == "mujoco" else ""))
    print(f"  client answer latency [us]: p50 {lat['p50']:.0f}  p99 {lat['p99']:.0f}  "
          f"p99.9 {lat['p99.9']:.0f}  max {lat['max']:.0f}; late (> {args.send_period} ms) "
          f"{result['client_late_answers']} of {int(lat['count'])} "
          f"({100 * (result['client_late_fraction'] or 0.0):.2f} %); superseded "
          f"{result['client_superseded']}")
    pro = result["client_processing_latency_us"]
    print(f"  the same from the return of recvmsg [us]: p50 {pro['p50']:.0f}  p99 "
          f"{pro['p99']:.0f}  p99.9 {pro['p99.9']:.0f}  max {pro['max']:.0f}")
    print(f"  control tick compute [us]: median {result['tick_compute_median_us']:.0f}, "
          f"p99 {result['tick_compute_p99_us']:.0f}")
    if c.get("answer_latency_us"):
        rt = c["answer_latency_us"]
        print(f"  controller: {c['active_cycles']} commanding cycles, {c['commands']} targets, "
              f"late answers {c['late']}, missed cycles {c['missed_cycles']}, rated below GOOD "
              f"{c['below_good_cycles']}, longest gap {c['max_gap_cycles']} cycles, unanswered "
              f"{c['unanswered_commanding']}, speed at the end {c['end_speeds_deg_s']} deg/s; "
              f"round trip [us] p50 {rt['p50']:.0f} p99 {rt['p99']:.0f} "
              f"p99.9 {rt['p99.9']:.0f}")
    g = result["gc"]
    print(f"  garbage collections ({g['mode']}) from the first tick on: " + "; ".join(
        f"gen {k}: {v['count']} x, median {v['median_us']:.0f} us, max {v['max_us']:.0f} us"
        for k, v in g["generations"].items()) + f" (before it: {g['before_the_first_tick']})"
          f"; load average {result['load_average_1min']:.2f}")
    o = result["client_overhead_us"]
    print(f"  FRI client alone (no socket, no control step) [us]: p50 {o['p50']:.1f}  "
          f"p99 {o['p99']:.1f}  p99.9 {o['p99.9']:.1f}")
    if args.json:
        args.json.write_text(json.dumps(result, indent=2, default=float) + "\n", encoding="utf-8")
    if not c:
        print(log, file=sys.stderr)
    return 0


if __name__ == "__main__":
    sys.exit(main())
