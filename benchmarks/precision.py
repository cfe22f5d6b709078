"""Precision on the paper scenario: precision mode against --mode free, both wrench sources.

For each seed (operator's off-axis direction, tremor phases, sensor noise) the paper scenario
runs four times; the table gives the max and RMS cross-axis deviation (x and z, the axes not
guided) from the recordings, and the ratio free / precision.

Run: ``.venv/bin/python benchmarks/precision.py [--seeds 5]``.
"""

from __future__ import annotations

import argparse
import tempfile
from pathlib import Path

import numpy as np
from common import guide


def cross_axis(rec) -> tuple[float, float]:  # type: ignore[no-untyped-def]
    d = (rec.tcp_position - rec.tcp_position[0])[:, [0, 2]] * 1e3
    return float(np.abs(d).max()), float(np.sqrt(np.mean(np.sum(d * d, axis=1))))


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--seeds", type=int, default=5)
    args = ap.parse_args(argv)
    results: dict[tuple[str, str], list[tuple[float, float, float]]] = {}
    with tempfile.TemporaryDirectory() as tmp:
        for seed in range(args.seeds):
            for wrench in ("ft", "joint-torque"):
                for mode in ("precision", "free"):
                    out = Path(tmp) / f"{wrench}-{mode}-{seed}"
                    _, rec = guide(out, wrench=wrench, seed=seed, guide_overrides={"mode": mode})
                    mx, rms = cross_axis(rec)
                    along = float((rec.tcp_position[-1, 1] - rec.tcp_position[0, 1]) * 1e3)
                    results.setdefault((wrench, mode), []).append((mx, rms, along))
    print(
        "| wrench | mode | moved along y [mm] | max cross-axis [mm] (median, worst) | "
        "RMS cross-axis [mm] (median) |"
    )
    print("|---|---|---|---|---|")
    for (wrench, mode), rows in results.items():
        a = np.array(rows)
        print(
            f"| {wrench} | {mode} | {np.median(a[:, 2]):.1f} | {np.median(a[:, 0]):.4f}, "
            f"{a[:, 0].max():.4f} | {np.median(a[:, 1]):.4f} |"
        )
    print()
    for wrench in ("ft", "joint-torque"):
        p = np.array(results[(wrench, "precision")])
        f = np.array(results[(wrench, "free")])
        print(
            f"- {wrench}: free / precision, max cross-axis deviation: "
            f"{np.median(f[:, 0] / p[:, 0]):.0f}x (median over {args.seeds} seeds); "
            f"RMS: {np.median(f[:, 1] / p[:, 1]):.0f}x"
        )
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
