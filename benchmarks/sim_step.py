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

With ``--parts``, ``read`` is split too: the operator and hand (``SimRobot._apply_operator``),
the physics steps (``TwinArm.advance`` on the realistic profile) and the reported state
(``SimRobot._make_state``), each timed around its call (medians, microseconds).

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


def _timed(obj: object, name: str, into: list[float]) -> None:
    """Replace the bound method ``name`` of ``obj`` by one that appends its duration [s]."""
    inner = getattr(obj, name)
    clock = time.perf_counter

    def timed(*args: object, **kwargs: object) -> object:
        t0 = clock()
        out = inner(*args, **kwargs)
        into.append(clock() - t0)
        return out

    setattr(obj, name, timed)


def measure(
    profile: str, ticks: int, seed: int = 0, split: dict[str, list[float]] | None = None
) -> dict[str, dict[str, float]]:
    """The parts' medians and p99 [us]; with ``split`` (a dict), the parts of ``read`` too."""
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
        if split is not None:
            _timed(robot, "_apply_operator", split.setdefault("operator and hand", []))
            if getattr(robot, "_twin", None) is not None:
                _timed(robot._twin, "advance", split.setdefault("physics (twin.advance)", []))
            _timed(robot, "_make_state", split.setdefault("state", []))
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
    ap.add_argument("--parts", action="store_true", help="split read into its parts")
    args = ap.parse_args(argv)
    profiles = ["ideal", "realistic"] if args.profile == "both" else [args.profile]
    print(f"load average {os.getloadavg()[0]:.2f}; {args.ticks} ticks; times in us")
    print(
        "| profile | read (operator + physics + state) | wrench (ft) | command | record row "
        "| sum of medians |"
    )
    print("|---|---|---|---|---|---|")
    split: dict[str, dict[str, list[float]]] = {}
    for profile in profiles:
        split[profile] = {} if args.parts else None  # type: ignore[assignment]
        r = measure(profile, args.ticks, split=split[profile])
        cells = " | ".join(f"{r[k]['median']:.1f} (p99 {r[k]['p99']:.0f})" for k in r)
        total = sum(v["median"] for v in r.values())
        print(f"| {profile} | {cells} | {total:.1f} |")
    for profile, got in split.items():
        if got:
            cells = ", ".join(f"{k} {float(np.median(v)) * 1e6:.1f}" for k, v in got.items())
            print(f"- {profile}, parts of read (medians, us): {cells}")
    _ = ROOT
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
