#!/usr/bin/env python3
"""Set up the project and run its main job or its tests, with nothing but python3.

    python3 dev.py demo   # virtualenv + install, then calibrate -> guide -> evaluate on the simulator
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
    if sys.version_info < (3, 11):
        sys.exit(f"hgcli needs Python 3.11 or newer, this is {sys.version.split()[0]}")
    if not (BIN / "python").exists():
        venv.EnvBuilder(with_pip=True).create(VENV)
        sh(BIN / "python", "-m", "pip", "install", "-q", "--upgrade", "pip")
    sh(BIN / "python", "-m", "pip", "install", "-q", "-e", f".{extras}")


def demo() -> None:
    setup()
    hg = BIN / "hg"
    run = ROOT / "runs" / "demo"
    steps = [[hg, "guide", "--out", run / "guide"]]
    if (ROOT / "hgcli" / "cli" / "calibrate.py").exists():
        steps.insert(0, [hg, "calibrate", "--tool", "default", "--output",
                         run / "tool-calibrated.toml"])
        steps[1] += ["--tool", run / "tool-calibrated.toml"]
    if (ROOT / "hgcli" / "cli" / "evaluate.py").exists():
        steps.append([hg, "evaluate", "report", run / "guide" / "recording.csv", "-o",
                      run / "report"])
    for step in steps:
        sh(*step)
    if (run / "report").exists():
        print(f"\nOpen the report: {run / 'report' / 'report.html'}")


def test() -> None:
    setup("[test]")
    sh(BIN / "python", "-m", "pytest", "-q", *sys.argv[2:])


if __name__ == "__main__":
    commands = {"demo": demo, "test": test}
    if len(sys.argv) < 2 or sys.argv[1] not in commands:
        sys.exit(__doc__)
    commands[sys.argv[1]]()
