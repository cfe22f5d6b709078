"""The simulator's own cost per control tick, without the control law: where sweeps spend time.

Opens the `sim` robot (``--profile`` ideal or realistic) with the paper scenario's operator and
the `ft` wrench source, and plays a fixed joint command (the start posture held) for
``--ticks`` ticks, timing each part of a tick separately:

- ``read``: ``robot.read()``, i.e. the operator's hand, the physics steps with the command's
  interpolation (and, on the realistic profile, the robot's position loop and gravity model),
  then the reported state and truth;
- ``wrench``: ``source.read()``, the flange sensor's sample with its noise;
- ``command``: ``robot.command(q)``, the servo's feed-forward;
- ``record``: one recording row formatted and appended (``hgcli.recording.RecordingWriter``).

Medians and p99 in microseconds, and the sum of the medians: the time the simulator adds to
every simulated millisecond (the real-time factor of ``hg guide --robot sim`` is at most
1 ms / (that + the control tick)). The machine is shared: compare the medians of one run.

Run: ``.venv/bin/python benchmarks/sim_step.py [--profile realistic] [--ticks 5000]``.
"""

from __future__ import annotations

import argparse
import os
import tempfile
import time
from pathlib import Path

import numpy as np
from common import ROOT

from hgcli import session
from hgcli.api import PluginContext
from hgcli.cli.common import default_scenario
from hgcli.recording import RecordingWriter, columns


def measure(profile: str, ticks: int, seed: int = 0) -> dict[str, dict[str, float]]:
    ctx = PluginContext(
        tool=session.load_tool("default"),
        period=0.001,
        seed=seed,
        scenario=default_scenario("sim", "paper"),
    )
    plugins = session.make_plugins("sim", "ft", ctx, {"profile": profile}, {})
    robot, source = plugins.robot, plugins.source
    source.bind(robot)
    parts = ("read", "wrench", "command", "record")
    t = {k: np.empty(ticks) for k in parts}
    with tempfile.TemporaryDirectory() as tmp, robot, source:
        cols = columns(robot.robot_model.n_joints)
        row = np.linspace(-1.0, 1.0, len(cols)) * np.pi  # 17 significant digits, as real rows
        with RecordingWriter(Path(tmp) / "r.csv", {}, columns=cols) as writer:
            state = robot.read()
            q = state.q.copy()
            clock = time.perf_counter
            for i in range(ticks):
                t0 = clock()
                state = robot.read()
                t1 = clock()
                source.read(state, None)  # type: ignore[arg-type]  # ft needs no kinematics
                t2 = clock()
                robot.command(q)
                t3 = clock()
                writer.write(row)
                t4 = clock()
                t["read"][i], t["wrench"][i] = t1 - t0, t2 - t1
                t["command"][i], t["record"][i] = t3 - t2, t4 - t3
    out = {}
    for k in parts:
        d = t[k] * 1e6
        out[k] = {"median": float(np.median(d)), "p99": float(np.percentile(d, 99))}
    return out


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--profile", choices=["ideal", "realistic", "both"], default="both")
    ap.add_argument("--ticks", type=int, default=5000)
    args = ap.parse_args(argv)
    profiles = ["ideal", "realistic"] if args.profile == "both" else [args.profile]
    print(f"load average {os.getloadavg()[0]:.2f}; {args.ticks} ticks; times in us")
    print(
        "| profile | read (operator + physics + state) | wrench (ft) | command | record row "
        "| sum of medians |"
    )
    print("|---|---|---|---|---|---|")
    for profile in profiles:
        r = measure(profile, args.ticks)
        cells = " | ".join(f"{r[k]['median']:.1f} (p99 {r[k]['p99']:.0f})" for k in r)
        total = sum(v["median"] for v in r.values())
        print(f"| {profile} | {cells} | {total:.1f} |")
    _ = ROOT
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
