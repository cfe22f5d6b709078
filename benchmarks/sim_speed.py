"""Simulation speed and memory: real-time factor of `hg guide --robot sim`, resident memory growth.

1. The paper scenario headless, on the ideal and the realistic profile with rerun off, and on
   the realistic one with rerun saving to a file: real-time factor = simulated time / wall
   time (the control tick included: what a sweep's run costs). ``--repeats`` runs of each,
   alternated, the median reported, with the load average (the machines are shared).
2. ``--minutes`` of simulated guiding back and forth at 1 kHz (the back-and-forth scenario),
   resident memory sampled every 10 s of simulated time: growth from the first minute to the end.

Run: ``.venv/bin/python benchmarks/sim_speed.py [--minutes 10]``.
"""

from __future__ import annotations

import argparse
import os
import tempfile
import time
from pathlib import Path

import numpy as np
from common import ROOT, rss_mb

from hgcli import session
from hgcli.cli.common import default_guide_config, default_scenario
from hgcli.guiding import GuideRequest, run_guide


class MemorySink:
    def __init__(self) -> None:
        self.samples: list[tuple[float, float]] = []
        self._next = 0.0

    def write(self, tick) -> None:  # type: ignore[no-untyped-def]
        if tick.state.time >= self._next:
            self.samples.append((tick.state.time, rss_mb()))
            self._next += 10.0

    def close(self) -> None:
        pass


#: The CPU time of this process [s] of each run() (rerun's logging process not included): on a
#: shared machine it says what a run costs where the wall time says how busy the others were.
CPU_S: list[float] = []


def run(
    out: Path,
    scenario: str,
    duration: float | None = None,
    rerun: bool = False,
    sinks: list | None = None,
    profile: str | None = None,
) -> tuple[float, float]:  # type: ignore[type-arg]
    extra = list(sinks or [])
    if rerun:
        from hgcli.viz.options import RerunOptions
        from hgcli.viz.sink import open_sink

        options = RerunOptions.from_cli("save", out / "run.rrd", None)
        sink = open_sink(options, out, session.load_tool("default"), "benchmark")
        if sink is not None:
            extra.append(sink)
    req = GuideRequest(
        robot="sim",
        wrench="ft",
        tool=session.load_tool("default"),
        guide=session.load_guide_config(default_guide_config("ft")),
        scenario=default_scenario("sim", scenario),
        out=out,
        duration=duration,
        extra_sinks=extra,
        robot_options={} if profile is None else {"profile": profile},
    )
    t0, c0 = time.perf_counter(), time.process_time()
    summary = run_guide(req)
    CPU_S.append(time.process_time() - c0)
    return summary["duration_s"], time.perf_counter() - t0


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--minutes", type=float, default=10.0)
    ap.add_argument("--repeats", type=int, default=3)
    args = ap.parse_args(argv)
    cases = [("ideal", False), ("realistic", False), ("realistic", True)]
    with tempfile.TemporaryDirectory() as tmp:
        results: dict[tuple[str, bool], list[tuple[float, float, float]]] = {c: [] for c in cases}
        load = os.getloadavg()[0]
        for r in range(args.repeats):
            for profile, rerun in cases:
                out = Path(tmp) / f"{profile}-{rerun}-{r}"
                try:
                    sim, wall = run(out, "paper", rerun=rerun, profile=profile)
                    results[(profile, rerun)].append((sim, wall, CPU_S[-1]))
                except (ImportError, AttributeError, TypeError) as err:
                    print(f"- paper scenario, {profile}, rerun: not measured ({err})")
        for (profile, rerun), got in results.items():
            if not got:
                continue
            factors = [sim / wall for sim, wall, _ in got]
            cpu_factors = [sim / cpu for sim, _, cpu in got]
            sim = got[0][0]
            wall = float(np.median([w for _, w, _ in got]))
            what = "rerun saving to a file" if rerun else "rerun off"
            print(
                f"- paper scenario, {profile} profile, {what}: {sim:.2f} s simulated in "
                f"{wall:.2f} s wall (median of {len(got)}): real-time factor "
                f"**{float(np.median(factors)):.1f}** (runs: "
                f"{', '.join(f'{f:.1f}' for f in factors)}); per CPU second of this process "
                f"{float(np.median(cpu_factors)):.1f}"
            )
        print(
            f"- load average (1 min) {load:.2f} at the start, {os.getloadavg()[0]:.2f} at the end"
        )
        if args.minutes <= 0:
            return 0
        mem = MemorySink()
        sim, wall = run(
            Path(tmp) / "c", "back-and-forth", duration=60.0 * args.minutes, sinks=[mem]
        )
        from hgcli.recording import read_recording

        rec = read_recording(Path(tmp) / "c" / "recording.csv")
        p = rec.tcp_position
        # Locked coordinates (x, z) at the end of the run, at rest, against the start.
        drift = np.abs(p[-1] - p[0]) * 1e3
        dev = np.abs(p - p[0]).max(axis=0) * 1e3
        print(
            f"- locked axes after {sim / 60:.1f} min of guiding back and forth along y "
            f"({int(np.ptp(p[:, 1]) * 1e3)} mm strokes): x and z at rest "
            f"{drift[0]:.4f} mm and {drift[2]:.4f} mm from the start; max cross-axis deviation "
            f"during the run x {dev[0]:.4f} mm, z {dev[2]:.4f} mm"
        )
        first = [m for t, m in mem.samples if t >= 60.0][:1] or [mem.samples[0][1]]
        growth = mem.samples[-1][1] - first[0]
        print(
            f"- {sim / 60:.1f} min of guiding back and forth at 1 kHz ({wall:.0f} s wall, "
            f"real-time factor {sim / wall:.1f}): resident memory {first[0]:.0f} MB after the "
            f"first minute, {mem.samples[-1][1]:.0f} MB at the end: growth **{growth:+.1f} MB** "
            f"(recording included)"
        )
    _ = ROOT
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
