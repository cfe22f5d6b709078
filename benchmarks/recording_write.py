"""What the loop's thread waits on when it writes a recording row: ``RecordingWriter.write``.

Compares the writer as shipped (each row formatted when written, a block of ``--block`` rows
written in one ``os.write``) with the block formatting it replaced (``np.savetxt`` of the whole
block when the block is full), alternated row by row on the same rows, and checks that both
files are the same bytes. Times per ``write()`` call in microseconds: median, mean, p99,
p99.9, max, and the block-ending calls apart.

Run: ``.venv/bin/python benchmarks/recording_write.py [--rows 5000]``.
"""

from __future__ import annotations

import argparse
import io
import os
import tempfile
import time
from pathlib import Path

import numpy as np

from hgcli.recording import RecordingWriter, columns


class BlockFormattingWriter(RecordingWriter):
    """The writer as it was: rows kept as arrays, the block formatted by ``np.savetxt``."""

    def write(self, row: np.ndarray) -> None:  # type: ignore[override]
        self._rows.append(row)  # type: ignore[arg-type]
        self.count += 1
        if len(self._rows) >= self._block:
            self.flush()

    def flush(self) -> None:
        if self._rows and self.failed is None:
            buf = io.StringIO()
            np.savetxt(buf, np.vstack(self._rows), fmt="%.17g", delimiter=",")
            self._append(buf.getvalue(), len(self._rows))


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--rows", type=int, default=5000)
    ap.add_argument("--block", type=int, default=250)
    args = ap.parse_args(argv)
    cols = columns(7)
    rows = np.random.default_rng(0).normal(size=(args.rows, len(cols)))
    times = {
        "np.savetxt per block (before)": np.empty(len(rows)),
        "per row (as shipped)": np.empty(len(rows)),
    }
    old_t, new_t = times.values()
    with tempfile.TemporaryDirectory() as tmp:
        old = BlockFormattingWriter(Path(tmp) / "old.csv", {}, block=args.block, columns=cols)
        new = RecordingWriter(Path(tmp) / "new.csv", {}, block=args.block, columns=cols)
        clock = time.perf_counter
        for i, row in enumerate(rows):
            t = clock()
            old.write(row)
            old_t[i] = clock() - t
            t = clock()
            new.write(row)
            new_t[i] = clock() - t
        old.close()
        new.close()
        same = (Path(tmp) / "old.csv").read_bytes() == (Path(tmp) / "new.csv").read_bytes()
    ends = np.arange(args.block - 1, len(rows), args.block)
    print(
        f"load average {os.getloadavg()[0]:.2f}; {len(rows)} rows of {len(cols)} columns, "
        f"block {args.block}; the two files are {'the same' if same else 'DIFFERENT'} bytes"
    )
    print("| writer | median [us] | mean | p99 | p99.9 | max | block-ending writes, median |")
    print("|---|---|---|---|---|---|---|")
    for name, t in times.items():
        us = t * 1e6
        print(
            f"| {name} | {np.median(us):.1f} | {us.mean():.1f} | "
            f"{np.percentile(us, 99):.0f} | {np.percentile(us, 99.9):.0f} | {us.max():.0f} | "
            f"{np.median(us[ends]):.0f} |"
        )
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
