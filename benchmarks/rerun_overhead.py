"""How much does live rerun logging cost the control loop?

Runs ``hgcli.guiding.run_guide`` on the paper scenario (simulation, ``ft`` wrench source,
1 kHz) with and without the rerun sink (saving to a ``.rrd``), alternating, and compares the
recording's ``tick_compute`` (read robot -> command sent) and ``tick_period`` columns, and the
time the sink's ``write`` takes on the loop's thread.

Two pacings:

- ``free``: the simulation runs as fast as it can (what ``hg guide`` does without a viewer);
  the loop's thread never waits, so the logging thread competes with it for the GIL: the
  worst case.
- ``1khz``: a pacing sink sleeps until the wall clock reaches the robot's clock, as a real
  robot's ``read()`` waits for the next FRI packet; the logging thread runs in those waits.

    .venv/bin/python benchmarks/rerun_overhead.py [--repeats 3] [--pacing both]
        [--where process,thread]

Numbers are medians over the repeats; compute and period in µs; ``late_ticks``: periods over
2 ms; ``write``: the sink's ``write`` on the loop's thread; the other users of the machine
make the tails noisy, so compare rows of one invocation.
"""

from __future__ import annotations

import argparse
import tempfile
import time
from pathlib import Path
from typing import Any

import numpy as np

from hgcli import session
from hgcli.cli import common
from hgcli.guiding import GuideRequest, run_guide
from hgcli.loop import Tick
from hgcli.recording import read_recording
from hgcli.viz.options import RerunMode, RerunOptions


class RealTime:
    """A sink that sleeps until the wall clock has caught up with the robot's clock."""

    def __init__(self) -> None:
        self.t0: float | None = None

    def write(self, tick: Tick) -> None:
        now = time.perf_counter()
        if self.t0 is None:
            self.t0 = now - tick.state.time
        lag = self.t0 + tick.state.time + 0.001 - now
        if lag > 0:
            time.sleep(lag)

    def close(self) -> None:
        pass


class Timed:
    """Wraps a sink and measures its ``write`` on the loop's thread."""

    def __init__(self, sink: Any) -> None:
        self.sink = sink
        self.times: list[float] = []

    def write(self, tick: Tick) -> None:
        start = time.perf_counter()
        self.sink.write(tick)
        self.times.append(time.perf_counter() - start)

    def close(self) -> None:
        self.sink.close()


def run_once(rerun: str, paced: bool, duration: float | None, out: Path) -> dict[str, float]:
    tool = session.load_tool("default")
    sinks: list[Any] = []
    timed = None
    if rerun:
        from hgcli.viz.sink import open_sink

        sink = open_sink(RerunOptions(RerunMode.SAVE), out, tool, "benchmark", where=rerun)
        assert sink is not None
        timed = Timed(sink)
        sinks.append(timed)
    if paced:
        sinks.append(RealTime())
    req = GuideRequest(robot="sim", wrench="ft", tool=tool,
                       guide=session.load_guide_config(common.default_guide_config("ft")),
                       out=out, scenario=common.default_scenario("sim", None),
                       duration=duration, extra_sinks=sinks)
    start = time.perf_counter()
    summary = run_guide(req)
    wall = time.perf_counter() - start
    rec = read_recording(out / "recording.csv")
    compute, period = rec["tick_compute"] * 1e6, rec["tick_period"][1:] * 1e6
    res = {
        "ticks": float(summary["ticks"]), "wall_s": wall,
        "compute_median": float(np.median(compute)),
        "compute_p99": float(np.percentile(compute, 99)),
        "compute_max": float(np.max(compute)),
        "period_p99": float(np.percentile(period, 99)),
        "period_max": float(np.max(period)),
        "late_ticks": float(np.sum(period > 2000.0)),
    }
    if timed is not None:
        w = np.array(timed.times) * 1e6
        res["write_median"] = float(np.median(w))
        res["write_p99"] = float(np.percentile(w, 99))
        res["rrd_MB"] = (out / "rerun.rrd").stat().st_size / 1e6
    return res


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--repeats", type=int, default=3)
    ap.add_argument("--duration", type=float, default=None,
                    help="robot seconds per run (default: the whole paper scenario)")
    ap.add_argument("--pacing", choices=["free", "1khz", "both"], default="both")
    ap.add_argument("--where", default="process,thread",
                    help="comma-separated sink variants to compare with off: process, thread")
    args = ap.parse_args()
    variants = ["", *[w for w in args.where.split(",") if w]]
    pacings = ["free", "1khz"] if args.pacing == "both" else [args.pacing]
    keys = ["compute_median", "compute_p99", "compute_max", "period_p99", "period_max",
            "late_ticks", "write_median", "write_p99", "rrd_MB", "wall_s"]
    print("| pacing | rerun | " + " | ".join(keys) + " |")
    print("|---|---|" + "---|" * len(keys))
    for pacing in pacings:
        results: dict[str, list[dict[str, float]]] = {v: [] for v in variants}
        for _ in range(args.repeats):
            for rerun in variants:  # alternate, so machine load drifts hit all
                with tempfile.TemporaryDirectory() as tmp:
                    results[rerun].append(run_once(rerun, pacing == "1khz", args.duration,
                                                   Path(tmp)))
        for rerun in variants:
            rows = results[rerun]
            cells = []
            for k in keys:
                vals = [r[k] for r in rows if k in r]
                cells.append(f"{np.median(vals):.1f}" if vals else "-")
            print(f"| {pacing} | {rerun or 'off'} | " + " | ".join(cells) + " |", flush=True)


if __name__ == "__main__":
    main()
