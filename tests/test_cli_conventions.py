"""The command line's conventions: -h, units in the help, one-line errors that name the
option, no run folder from a refused invocation, Ctrl-C ends with 130 after flushing."""

from __future__ import annotations

import json
import os
import signal
import subprocess
import sys
import time
from pathlib import Path

import pytest

from hgcli.cli.main import main

HG = [sys.executable, "-m", "hgcli.cli.main"]


def test_h_is_help(capsys: pytest.CaptureFixture[str]) -> None:
    assert main(["-h"]) == 0
    assert "Usage: hg" in capsys.readouterr().out
    assert main(["guide", "-h"]) == 0
    assert "--no-tool-check" in capsys.readouterr().out


@pytest.mark.parametrize(
    ("command", "unit"),
    [(["calibrate"], "Wait at each pose [s]"), (["calibrate"], "[deg]"), (["guide"], "[Hz]")],
)
def test_units_survive_in_the_help(
    capsys: pytest.CaptureFixture[str], command: list[str], unit: str
) -> None:
    os.environ["COLUMNS"] = "250"  # one line per option
    try:
        assert main([*command, "--help"]) == 0
    finally:
        del os.environ["COLUMNS"]
    assert unit in capsys.readouterr().out


@pytest.mark.parametrize(
    ("args", "expected"),
    [
        (["guide", "--bogus"], "hg guide: error: No such option: --bogus"),
        (["guide", "--duration", "abc"], "Invalid value for '--duration'"),
        (["nosuch"], "No such command 'nosuch'"),
        (["guide", "--mode", "bad"], "hg: error: --mode: 'bad': expected one of precision"),
        (["guide", "--duration", "0"], "hg: error: --duration: 0: must be a positive"),
        (["guide", "--duration", "-2"], "hg: error: --duration: -2: must be a positive"),
        (["guide", "-R", "bogus=1"], "hg: error: sim options: bogus = 1: unknown field"),
        # found only once the run folder is made, when the plugins are constructed
        (["guide", "-W", "bogus=1"], "bogus = 1: unknown field"),
    ],
)
def test_errors_are_one_line_naming_the_option(
    tmp_path: Path, capsys: pytest.CaptureFixture[str], args: list[str], expected: str
) -> None:
    out = tmp_path / "run"
    code = main([*args, "--out", str(out)] if args[0] == "guide" else args)
    err = capsys.readouterr().err
    assert code == 2
    assert len(err.strip().splitlines()) == 1 and expected in err, err
    assert "guide.toml" not in err
    assert not out.exists()


def test_ctrl_c_holds_flushes_and_exits_130(tmp_path: Path) -> None:
    out = tmp_path / "run"
    proc = subprocess.Popen(
        [*HG, "guide", "--operator", "hands-off", "--duration", "120", "--rerun", "off",
         "--out", str(out)],  # fmt: skip
        stdout=subprocess.PIPE,
        stderr=subprocess.PIPE,
        text=True,
    )
    deadline = time.monotonic() + 60.0
    recording = out / "recording.csv"
    while time.monotonic() < deadline and not (
        recording.exists() and recording.stat().st_size > 20_000
    ):
        time.sleep(0.1)
    proc.send_signal(signal.SIGINT)
    stdout, stderr = proc.communicate(timeout=60)
    assert proc.returncode == 130, stderr
    summary = json.loads((out / "summary.json").read_text())
    assert summary["interrupted"] and "interrupted" in summary["reason"]
    assert summary["ticks"] > 0 and "ended: interrupted" in stdout
    assert "hg: interrupted" in stderr


HG_SCRIPT = [sys.executable, "-c", "import sys; from hgcli.cli.entry import main; sys.exit(main())"]


@pytest.mark.slow
@pytest.mark.parametrize("signum", [signal.SIGINT, signal.SIGTERM])
def test_an_interrupt_during_start_up_is_one_line_and_130(tmp_path: Path, signum: int) -> None:
    """Ctrl-C or SIGTERM at any moment of `hg guide`'s start-up (imports of the plugins and
    the numerical libraries, opening the robot, the tool check) or of its run: exit 130 and one
    line, never a traceback; a run folder is either absent or has its summary."""
    name = "terminated (SIGTERM)" if signum == signal.SIGTERM else "interrupted"
    for delay in (0.6, 1.2, 2.0, 3.0):
        out = tmp_path / f"run{delay}"
        proc = subprocess.Popen(
            [*HG_SCRIPT, "guide", "--operator", "hands-off", "--duration", "3", "--rerun", "off",
             "--out", str(out)],  # fmt: skip
            stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True,
        )  # fmt: skip
        time.sleep(delay)
        proc.send_signal(signum)
        _, stderr = proc.communicate(timeout=120)
        if proc.returncode == 0:  # the run ended before the signal (a fast machine)
            continue
        if proc.returncode == -signum and not stderr:
            # The run ended first and the signal came while the interpreter exited: Python
            # gives the signals their default action back there, so it ends the process,
            # with the command's work all done and written (measured: "duration 3 s reached").
            summary = json.loads((out / "summary.json").read_text())
            assert not summary["interrupted"] and summary["ok"], (delay, summary["reason"])
            continue
        assert proc.returncode == 130, (delay, stderr)
        assert len(stderr.strip().splitlines()) == 1 and f"hg: {name}" in stderr, (delay, stderr)
        if out.exists():
            assert (out / "summary.json").exists(), (delay, sorted(os.listdir(out)))
            assert not (out / "run.lock").exists()
