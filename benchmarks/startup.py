"""Start-up: `hg --help` (no heavy import before it is needed), and `hg guide`'s time from the
process start to its first control tick, with the numpy engine and with the compiled one
(cold: an empty compilation cache, the first run on a machine; warm: the cache filled).

Run: ``.venv/bin/python benchmarks/startup.py [--runs 5]``.
"""

from __future__ import annotations

import argparse
import os
import statistics
import subprocess
import sys
import tempfile
import textwrap
import time
from pathlib import Path

from common import ROOT

#: Runs `hg guide` in the child and prints the wall time of its first tick (the first tick of
#: any loop: the tool check's, when the robot is first commanded).
CHILD = textwrap.dedent(
    """
    import sys, time
    from hgcli import loop

    run = loop.run

    class First:
        def write(self, tick):
            if tick.number == 0 and not hasattr(First, "t"):
                First.t = time.time()
                print(f"FIRST_TICK {First.t!r}", flush=True)

        def close(self):
            pass

    def first_tick_run(robot, source, kinematics, commander, sinks=(), *args, **kwargs):
        return run(robot, source, kinematics, commander, [*sinks, First()], *args, **kwargs)

    loop.run = first_tick_run
    from hgcli.cli.main import main

    sys.argv = ["hg", "guide", *sys.argv[1:]]
    main()
    """
)


def help_times(runs: int) -> list[float]:
    times = []
    for _ in range(runs):
        t0 = time.perf_counter()
        subprocess.run(
            [sys.executable, "-m", "hgcli.cli.main", "--help"],
            cwd=ROOT,
            check=True,
            capture_output=True,
        )
        times.append(time.perf_counter() - t0)
    return times


def first_tick(config: Path, out: Path, cache: Path) -> float:
    """Seconds from starting `hg guide` to its first tick."""
    env = dict(os.environ, NUMBA_CACHE_DIR=str(cache))
    args = ["--config", str(config), "--duration", "0.05", "--out", str(out), "--rerun", "off"]
    t0 = time.time()
    proc = subprocess.run(
        [sys.executable, "-c", CHILD, *args],
        cwd=ROOT,
        capture_output=True,
        text=True,
        env=env,
        check=False,
    )
    for line in proc.stdout.splitlines():
        if line.startswith("FIRST_TICK "):
            return float(line.split()[1]) - t0
    raise RuntimeError(f"no first tick (exit {proc.returncode}): {proc.stderr[-500:]}")


def summary(values: list[float]) -> str:
    return (
        f"median **{statistics.median(values):.2f} s**, min {min(values):.2f} s, "
        f"max {max(values):.2f} s ({len(values)} runs)"
    )


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--runs", type=int, default=5)
    args = ap.parse_args(argv)
    times = help_times(7)
    print(
        f"- `hg --help`: median **{statistics.median(times):.3f} s**, "
        f"min {min(times):.3f} s, max {max(times):.3f} s (7 runs)"
    )
    guide = (ROOT / "configs" / "guide.toml").read_text(encoding="utf-8")
    with tempfile.TemporaryDirectory() as tmp:
        root = Path(tmp)
        configs = {}
        for engine in ("numpy", "compiled"):
            configs[engine] = root / f"guide-{engine}.toml"
            configs[engine].write_text(f'engine = "{engine}"\n{guide}', encoding="utf-8")
        cache = root / "numba-cache"
        cold = first_tick(configs["compiled"], root / "cold", cache)
        results: dict[str, list[float]] = {"numpy": [], "compiled": []}
        for i in range(args.runs):  # alternated, so that both see the same load
            for engine, path in configs.items():
                results[engine].append(first_tick(path, root / f"{engine}-{i}", cache))
    numpy_s, warm_s = statistics.median(results["numpy"]), statistics.median(results["compiled"])
    print(f"- `hg guide` (simulation), process start to first tick, numpy engine: "
          f"{summary(results['numpy'])}")  # fmt: skip
    print(f"- the same, compiled engine, compilation cache filled: {summary(results['compiled'])}"
          f"; **{warm_s - numpy_s:+.2f} s** against numpy")  # fmt: skip
    print(f"- the same, compiled engine, first run (empty cache: compiling): **{cold:.1f} s** "
          f"({cold - numpy_s:+.1f} s against numpy)")  # fmt: skip
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
