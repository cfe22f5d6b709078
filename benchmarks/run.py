"""Run every benchmark and rewrite docs/performance.md with the results.

    .venv/bin/python benchmarks/run.py           # the full set, about 20 minutes
    .venv/bin/python benchmarks/run.py --quick   # shorter runs (about 5 minutes), for a check

Each benchmark is a script of this folder that prints Markdown; this one runs them one after
the other (never in parallel: they measure time), and writes their output with the machine's
description, the date and the goals beside the numbers. Numbers, not assertions: nothing here
fails because the machine was slow.
"""

from __future__ import annotations

import argparse
import datetime as _dt
import os
import platform
import subprocess
import sys
import time
from importlib import metadata
from pathlib import Path

HERE = Path(__file__).resolve().parent
ROOT = HERE.parent

GOALS = """| benchmark | goal on a 2-core machine |
|---|---|
| control tick (wrench in -> joint command out), by stage | median <= 50 us, p99.9 <= 200 us |
| FRI answer latency, loopback, 1 ms send period, 10 min (measured without rerun: the FRI benchmark records to CSV only) | p99.9 <= 300 us, no answer later than the send period |
| simulation: `hg guide --robot sim` headless, paper scenario | real-time factor >= 10 (>= 5 with rerun saving) |
| memory over 10 minutes at 1 kHz | resident memory grows by <= 5 MB |
| `hg --help` start-up | <= 0.5 s |
| precision: paper scenario, precision mode against `--mode free`, both wrench sources, 5 seeds | max and RMS cross-axis deviation, and their ratio |
| calibration: mass and centre-of-mass error against sensor noise and number of poses | a table |
| Net F/T: record arrival -> use in the control step | median and p99 |
"""


def machine() -> str:
    cpu = "unknown CPU"
    try:
        for line in Path("/proc/cpuinfo").read_text().splitlines():
            if line.startswith("model name"):
                cpu = line.split(":", 1)[1].strip()
                break
    except OSError:
        pass
    mem = ""
    try:
        kb = int(Path("/proc/meminfo").read_text().split()[1])
        mem = f", {kb / 1024 / 1024:.0f} GiB RAM"
    except (OSError, ValueError, IndexError):
        pass
    load = ""
    try:
        load = f", load average at start {os.getloadavg()[0]:.2f}"
    except OSError:
        pass
    versions = ", ".join(
        f"{p} {metadata.version(p)}"
        for p in ("numpy", "mujoco", "pin", "rerun-sdk", "typer", "pydantic")
    )
    return (
        f"{cpu}, {os.cpu_count()} cores{mem}{load}; {platform.system()} "
        f"{platform.release()}; Python {platform.python_version()}; {versions}"
    )


def run(name: str, args: list[str], timeout: float) -> str:
    print(f"== {name}: {' '.join(args)}", flush=True)
    t0 = time.perf_counter()
    try:
        proc = subprocess.run(
            [sys.executable, str(HERE / args[0]), *args[1:]],
            cwd=HERE,
            capture_output=True,
            text=True,
            timeout=timeout,
        )
        out = proc.stdout.strip()
        if proc.returncode != 0:
            tail = "\n".join(proc.stderr.strip().splitlines()[-5:])
            out += f"\n\n(exit {proc.returncode}: `{tail}`)"
    except subprocess.TimeoutExpired:
        out = f"(not finished within {timeout:.0f} s)"
    took = time.perf_counter() - t0
    print(out, flush=True)
    return f"{out}\n\n<sub>`benchmarks/{' '.join(args)}`, {took:.0f} s</sub>\n"


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--quick", action="store_true", help="shorter runs")
    ap.add_argument("--output", type=Path, default=ROOT / "docs" / "performance.md")
    args = ap.parse_args(argv)
    q = args.quick
    benches = [
        ("Control tick", ["control_tick.py", "--ticks", "5000" if q else "20000"], 300),
        ("Start-up", ["startup.py"], 120),
        (
            "Simulation speed, memory, locked-axis drift",
            ["sim_speed.py", "--minutes", "1" if q else "10"],
            900,
        ),
        ("Precision", ["precision.py", "--seeds", "2" if q else "5"], 900),
        (
            "Calibration accuracy",
            ["calibration.py"]
            + (["--noise", "0.05", "--poses", "12"] if q else ["--noise", "0.05", "0.2"]),
            900,
        ),
        ("Net F/T latency", ["netft_latency.py", "--seconds", "2" if q else "5"], 300),
        (
            "FRI answer latency",
            [
                "fri_latency.py",
                "--send-period",
                "1",
                "--duration",
                "20" if q else "600",
                "--realtime-priority",
                "50",
            ],
            1200,
        ),
        ("Rerun logging", ["rerun_overhead.py", "--repeats", "1" if q else "2"], 900),
    ]
    started = _dt.datetime.now(_dt.UTC)
    sections = [run(name, cmd, timeout) for name, cmd, timeout in benches]
    lines = [
        "# Performance",
        "",
        f"Measured {started:%Y-%m-%d %H:%M} UTC by `benchmarks/run.py{' --quick' if q else ''}` "
        "(this file is rewritten by it).",
        "",
        f"Machine: {machine()}.",
        "",
        "These machines are shared: tails (p99.9, max) include other processes' load. Goals:",
        "",
        GOALS,
        "To reproduce: `python3 dev.py test` once (sets up `.venv`), then "
        "`.venv/bin/python benchmarks/run.py`.",
        "",
    ]
    for (name, _, _), body in zip(benches, sections, strict=True):
        lines += [f"## {name}", "", body]
    notes = HERE / "performance-notes.md"
    if notes.exists():
        lines += ["# Notes", "", notes.read_text(encoding="utf-8")]
    args.output.write_text("\n".join(lines), encoding="utf-8")
    print(f"wrote {args.output}")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
