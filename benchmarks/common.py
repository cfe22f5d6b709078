"""Shared helpers of the benchmarks: running `hg guide` in-process and reading results."""

from __future__ import annotations

import sys
from pathlib import Path
from typing import Any

ROOT = Path(__file__).resolve().parent.parent
sys.path.insert(0, str(ROOT / "tests"))

from sim_runs import guide, max_abs_deviation_mm  # noqa: E402

__all__ = ["ROOT", "guide", "max_abs_deviation_mm", "rss_mb"]


def rss_mb() -> float:
    """Resident memory of this process [MB] (Linux /proc)."""
    for line in Path("/proc/self/status").read_text().splitlines():
        if line.startswith("VmRSS:"):
            return int(line.split()[1]) / 1024.0
    return float("nan")


def fmt(value: Any, digits: int = 4) -> str:
    return f"{value:.{digits}f}" if isinstance(value, float) else str(value)
