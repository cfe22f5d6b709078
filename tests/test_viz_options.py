"""The shared --rerun options: modes, defaults, addresses, bad input (no rerun import needed)."""

from __future__ import annotations

import subprocess
import sys
from pathlib import Path

import pytest

from hgcli.errors import ConfigError
from hgcli.viz.options import DEFAULT_URL, RerunMode, RerunOptions, display_available, parse_url


def test_auto_is_a_viewer_with_a_display_else_a_file() -> None:
    opts = RerunOptions.from_cli("auto")
    assert opts.resolved_mode({"DISPLAY": ":0"}) is RerunMode.SPAWN
    assert opts.resolved_mode({"WAYLAND_DISPLAY": "wayland-0"}) is RerunMode.SPAWN
    assert opts.resolved_mode({}) is RerunMode.SAVE
    assert opts.resolved_mode({"DISPLAY": ""}) is RerunMode.SAVE
    assert not display_available({})


def test_explicit_modes_are_kept_and_off_disables() -> None:
    for mode in ("spawn", "save", "connect", "SAVE"):
        opts = RerunOptions.from_cli(mode)
        assert opts.resolved_mode({}) is RerunMode(mode.lower())
        assert opts.enabled
    assert not RerunOptions.from_cli(RerunMode.OFF).enabled


def test_unknown_mode_is_one_line_naming_the_option() -> None:
    with pytest.raises(ConfigError, match=r"^--rerun: 'screen' is not one of auto, spawn"):
        RerunOptions.from_cli("screen")


def test_file_defaults_to_the_run_folder(tmp_path: Path) -> None:
    assert RerunOptions().file_path(tmp_path) == tmp_path / "rerun.rrd"
    own = tmp_path / "x" / "mine.rrd"
    assert RerunOptions.from_cli("save", own).file_path(tmp_path) == own


def test_url_implies_connect_and_is_normalised() -> None:
    opts = RerunOptions.from_cli("auto", None, "10.0.0.5")
    assert opts.mode is RerunMode.CONNECT
    assert opts.endpoint().url == "rerun+http://10.0.0.5:9876/proxy"
    assert RerunOptions.from_cli("save", None, "h:1").mode is RerunMode.SAVE
    assert RerunOptions().endpoint().url == DEFAULT_URL


@pytest.mark.parametrize(("text", "url", "port"), [
    ("robot-pc:9000", "rerun+http://robot-pc:9000/proxy", 9000),
    ("rerun+http://192.168.1.2:9877/proxy", "rerun+http://192.168.1.2:9877/proxy", 9877),
    ("rerun+https://viewer.example/proxy", "rerun+https://viewer.example:9876/proxy", 9876),
    ("rerun://[::1]:9876", "rerun://[::1]:9876/proxy", 9876),
])
def test_parse_url(text: str, url: str, port: int) -> None:
    ep = parse_url(text)
    assert ep.url == url and ep.port == port


@pytest.mark.parametrize(("text", "message"), [
    ("", "empty address"),
    ("http://host:9876/proxy", "scheme 'http'"),
    ("host:notaport", "bad port"),
    ("rerun+http://:9876/proxy", "no host"),
    ("host:9876/other", "path '/other'"),
])
def test_bad_url_is_one_line_naming_the_option(text: str, message: str) -> None:
    with pytest.raises(ConfigError) as err:
        RerunOptions.from_cli("connect", None, text)
    assert str(err.value).startswith("--rerun-url: ") and message in str(err.value)
    assert "\n" not in str(err.value)


def test_commands_that_do_not_log_do_not_import_rerun() -> None:
    code = ("import sys, hgcli.cli.main, hgcli.viz, hgcli.viz.options, hgcli.viz.scene, "
            "hgcli.viz.frames; print(sorted(m for m in sys.modules if m.split('.')[0] in "
            "('rerun', 'rerun_bindings')))")
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True,
                         check=True).stdout
    assert out.strip() == "[]"


def test_guide_has_the_rerun_options(capsys: pytest.CaptureFixture[str]) -> None:
    from hgcli.cli.main import main

    assert main(["guide", "--help"]) == 0
    out = capsys.readouterr().out
    for option in ("--rerun ", "--rerun-file", "--rerun-url"):
        assert option in out


@pytest.mark.parametrize("command", ["guide", "calibrate"])
def test_a_folder_as_rerun_file_is_one_line_before_anything_runs(tmp_path: Path,
                                                                  command: str) -> None:
    """Before: the run went through and rerun's writer waited for ever at exit. The timeout
    turns a hang into a failure (the negative control: without the check the command hangs)."""
    folder = tmp_path / "views"
    folder.mkdir()
    hg = str(Path(sys.executable).parent / "hg")
    done = subprocess.run([hg, command, "--rerun", "save", "--rerun-file", str(folder),
                           "--out", str(tmp_path / "run"), *(
                               ["--duration", "0.2"] if command == "guide" else [])],
                          capture_output=True, text=True, timeout=120, stdin=subprocess.DEVNULL)
    lines = done.stderr.strip().splitlines()
    assert done.returncode == 2 and len(lines) == 1, done.stderr
    assert lines[0] == (f"hg: error: --rerun-file: {folder} is a folder; give a file, e.g. "
                        f"{folder / 'rerun.rrd'}")
    assert not (tmp_path / "run").exists() and list(folder.iterdir()) == []


def test_a_fifo_as_rerun_file_is_refused(tmp_path: Path) -> None:
    import os

    fifo = tmp_path / "pipe"
    os.mkfifo(fifo)
    with pytest.raises(ConfigError, match="not a regular file"):
        RerunOptions.from_cli("save", fifo)
    assert RerunOptions.from_cli("save", tmp_path / "x.rrd").file == tmp_path / "x.rrd"
    assert RerunOptions.from_cli("off", fifo).mode is RerunMode.OFF  # off: never opened
