"""Shell completion: `hg --show-completion SHELL` prints the script, and the script's protocol
(the _HG_COMPLETE variable) completes subcommands and options."""

from __future__ import annotations

import os
import subprocess
import sys
from pathlib import Path

import pytest

HG = str(Path(sys.executable).parent / "hg")


def _hg(*args: str, **env: str) -> subprocess.CompletedProcess[str]:
    return subprocess.run(
        [HG, *args],
        capture_output=True,
        text=True,
        timeout=120,
        env={**os.environ, **env},
        stdin=subprocess.DEVNULL,
    )


@pytest.mark.parametrize("shell", ["bash", "zsh", "fish"])
def test_show_completion_prints_a_script_for_the_shell(shell: str) -> None:
    done = _hg("--show-completion", shell)
    assert done.returncode == 0, done.stderr
    assert "_HG_COMPLETE" in done.stdout or "_hg_completion" in done.stdout
    assert "complete" in done.stdout


def test_the_script_completes_subcommands_and_options() -> None:
    done = _hg(COMP_WORDS="hg cal", COMP_CWORD="1", _HG_COMPLETE="complete_bash")
    assert done.returncode == 0 and done.stdout.split() == ["calibrate"]
    done = _hg(COMP_WORDS="hg guide --mo", COMP_CWORD="2", _HG_COMPLETE="complete_bash")
    assert done.stdout.split() == ["--mode"]


def test_help_names_the_completion_options_which_exist_only_with_add_completion() -> None:
    """The negative control of the tests above: an app without add_completion has no
    --show-completion (exit 2, unknown option)."""
    import typer
    from typer.testing import CliRunner

    assert "--install-completion" in _hg("-h").stdout
    off = typer.Typer(add_completion=False)

    @off.command()
    def nothing() -> None:
        """Do nothing."""

    assert CliRunner().invoke(off, ["--show-completion", "bash"]).exit_code == 2
