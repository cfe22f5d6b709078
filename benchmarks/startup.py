"""Start-up time of `hg --help` (no heavy import before it is needed)."""

from __future__ import annotations

import statistics
import subprocess
import sys
import time

from common import ROOT


def main() -> int:
    times = []
    for _ in range(7):
        t0 = time.perf_counter()
        subprocess.run(
            [sys.executable, "-m", "hgcli.cli.main", "--help"],
            cwd=ROOT,
            check=True,
            capture_output=True,
        )
        times.append(time.perf_counter() - t0)
    print(
        f"- `hg --help`: median **{statistics.median(times):.3f} s**, "
        f"min {min(times):.3f} s, max {max(times):.3f} s (7 runs)"
    )
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
