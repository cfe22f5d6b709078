"""A fixed-memory latency histogram: 1 µs bins, exact count, maximum and percentiles.

A long session at 1 kHz produces millions of samples; the histogram keeps 100 000 counters
(0 ... 100 ms) and the largest value whatever the length of the run.
"""

from __future__ import annotations

import numpy as np

__all__ = ["LatencyHistogram"]


class LatencyHistogram:
    """Counts of durations [s] in bins of ``resolution_s``; longer than ``limit_s``: overflow.

    Args:
        resolution_s: bin width [s].
        limit_s: durations at or above this [s] count in the overflow bin.
    """

    def __init__(self, resolution_s: float = 1e-6, limit_s: float = 0.1) -> None:
        self.resolution_s = resolution_s
        self._bins = np.zeros(int(round(limit_s / resolution_s)) + 1, dtype=np.int64)
        self._last = len(self._bins) - 1
        # the same counters through a memoryview: an increment per answer costs a third of
        # numpy's scalar indexing (two per answer in the driver)
        self._view = memoryview(self._bins)
        self.count = 0
        self.max_s = 0.0

    def add(self, seconds: float) -> None:
        i = int(seconds / self.resolution_s) if seconds > 0.0 else 0
        self._view[i if i < self._last else self._last] += 1
        self.count += 1
        if seconds > self.max_s:
            self.max_s = seconds

    def count_above(self, seconds: float) -> int:
        """How many durations exceeded ``seconds`` (to the bin resolution)."""
        i = int(seconds / self.resolution_s) + 1
        return int(self._bins[min(i, self._last):].sum())

    def percentile(self, p: float) -> float:
        """The ``p``-th percentile [s] (upper edge of its bin; the maximum in the overflow)."""
        if self.count == 0:
            return float("nan")
        rank = int(np.ceil(p / 100.0 * self.count))
        i = int(np.searchsorted(np.cumsum(self._bins), max(rank, 1)))
        if i >= self._last:
            return self.max_s
        return min((i + 1) * self.resolution_s, self.max_s)

    def summary_us(self) -> dict[str, float]:
        """Count, p50, p99, p99.9 and maximum [µs]."""
        return {
            "count": float(self.count),
            "p50": self.percentile(50) * 1e6,
            "p99": self.percentile(99) * 1e6,
            "p99.9": self.percentile(99.9) * 1e6,
            "max": self.max_s * 1e6,
        }
