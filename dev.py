#!/usr/bin/env python3
"""Set up the project and run its main job or its tests, with nothing but python3.

    python3 dev.py demo   # virtualenv + install, then calibrate, guide, evaluate (simulator)
    python3 dev.py test   # virtualenv + install with test extras, then the whole test suite

The virtualenv is ``.venv`` beside this file; it is created on first use and reused after.
"""

from __future__ import annotations

import os
import subprocess
import sys
import venv
from pathlib import Path

ROOT = Path(__file__).resolve().parent
VENV = ROOT / ".venv"
BIN = VENV / ("Scripts" if os.name == "nt" else "bin")


def sh(*args: str | Path) -> None:
    print("+", " ".join(str(a) for a in args), flush=True)
    subprocess.run([str(a) for a in args], check=True, cwd=ROOT)


def setup(extras: str = "") -> None:
    if sys.version_info < (3, 11):  # noqa: UP036 - dev.py runs under any python3
        sys.exit(f"hgcli needs Python 3.11 or newer, this is {sys.version.split()[0]}")
    if not (BIN / "python").exists():
        venv.EnvBuilder(with_pip=True).create(VENV)
        sh(BIN / "python", "-m", "pip", "install", "-q", "--upgrade", "pip")
    sh(BIN / "python", "-m", "pip", "install", "-q", "-e", f".{extras}")


def demo() -> None:
    """calibrate -> guide -> evaluate on the simulator, with a sensor whose zero has drifted."""
    setup()
    hg = BIN / "hg"
    run = ROOT / "runs" / "demo"
    sim = [
        "--robot-config",
        ROOT / "configs/sim/demo-robot.toml",
        "--wrench-config",
        ROOT / "configs/sim/demo-sensor.toml",
    ]
    tool = run / "tool-calibrated.toml"
    sh(hg, "calibrate", "--tool", "default", "--output", tool, "--out", run / "calibrate", *sim)
    sh(hg, "guide", "--tool", tool, "--out", run / "guide", *sim)
    sh(hg, "guide", "--tool", tool, "--mode", "free", "--out", run / "guide-free", *sim)
    sh(
        hg,
        "evaluate",
        "report",
        run / "guide" / "recording.csv",
        run / "guide-free" / "recording.csv",
        "-o",
        run / "report",
    )
    print(f"\nOpen the report: {run / 'report' / 'report.html'}")


def test() -> None:
    setup("[test]")
    sh(BIN / "python", "-m", "pytest", "-q", *sys.argv[2:])


if __name__ == "__main__":
    commands = {"demo": demo, "test": test}
    if len(sys.argv) < 2 or sys.argv[1] not in commands:
        sys.exit(__doc__)
    commands[sys.argv[1]]()
