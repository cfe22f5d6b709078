"""Every `hg` command the documentation shows is run, and must work.

The convention: a command is a line of a fenced block marked ``sh``, ``bash`` or ``console`` in
README.md or docs/*.md that starts with ``hg `` or ``.venv/bin/hg `` (after an optional ``$ ``
prompt); a line ending in ``\\`` continues on the next; ``#`` starts a comment. Other lines
of those blocks (``python3 dev.py``, benchmarks, ``Xvfb``) are not `hg` commands.

Each documentation file's commands run in order, in a fresh folder that links ``docs`` and
``configs`` of the repository (so that ``runs/...`` and ``my-tool.toml`` land there), without
a display. Fast tier: an ``hg guide`` runs at most 0.5 s (``--duration`` added or shortened).
Slow tier (``-m slow``): the commands that cannot be shortened, as written. A program shown in a
second terminal (``hg fri-sim``, ``hg netft-sim``) runs in the background, on free ports, while
the next command talks to it (``PAIRS``). Commands that need hardware, the example plugin or a
file of the reader's are skipped with the reason, in ``SKIPPED``; every other command runs.
The test prints how many it ran.
"""

from __future__ import annotations

import os
import re
import shlex
import signal
import socket
import subprocess
import sys
from dataclasses import dataclass
from pathlib import Path

import pytest
from fri_link import free_udp_port

ROOT = Path(__file__).resolve().parent.parent
DOCS = [ROOT / "README.md", *sorted((ROOT / "docs").glob("*.md"))]
HG = str(Path(sys.executable).parent / "hg")
FAST_DURATION_S = 0.5

#: Commands not run here, with the reason (and where the same path is tested).
SKIPPED = {
    "hg guide --robot iiwa --wrench netft --wrench-option host=192.168.1.1": (
        "needs a real Net F/T at 192.168.1.1 (tests/test_netft_*.py run the client)"
    ),
    "hg guide --robot iiwa --wrench netft --wrench-config netft.toml": (
        "needs a real iiwa and Net F/T"
    ),
    "hg guide --robot iiwa --robot-config robot.toml --wrench joint-torque --config "
    "docs/fri/sign-check.toml --duration 3": "needs a real iiwa (robot.toml: its address)",
    "hg guide --robot acme-arm --robot-option model=ur5e --wrench acme-push --operator none "
    "--duration 1.5 --rerun off --out runs/acme": (
        "the example plugin of docs/plugins.md (tests/test_plugin_docs.py)"
    ),
    "hg acme-hello --name bench": "the example plugin of docs/plugins.md",
    "hg evaluate sweep my-sweep.toml -o runs/sweep --workers 4 --duration 5": (
        "my-sweep.toml is the reader's own file"
    ),
    "hg evaluate path-error RUN/recording.csv --nominal RUN/waypoints.toml": (
        "RUN is the reader's run folder of a taught run (tests/test_teach.py)"
    ),
    "DISPLAY=:99 hg guide": "needs Xvfb and the rerun viewer",
    "hg evaluate sweep baseline -o runs/sweep-baseline": (
        "50 twin runs, minutes; it exits 1 (some run failed) while the joint-torque source is not "
        "usable on the twin (docs/control.md); tests/test_sweep.py runs sweeps end to end"
    ),
}

FRI_SIM = "hg fri-sim --send-period 5 --operator paper"
NETFT_SIM = (
    "hg netft-sim --port 49152 --http-port 8080 --rate 7000 --force 0,0,11.77 --fault drop=0.01"
)

#: A program the documentation starts in a second terminal, and the command that talks to it
#: (the next one): the first runs in the background until the second is done, on free ports.
PAIRS = {
    FRI_SIM: "hg guide --robot iiwa --robot-config docs/fri/loopback.toml --wrench joint-torque",
    NETFT_SIM: "hg guide --robot sim --wrench netft -W host=127.0.0.1 -W http_port=8080 -W "
    "max_missed_ticks=10",
}

#: Commands that cannot be shortened: the slow tier runs them as written (with their file's
#: commands before them).
SLOW = {
    "hg calibrate --robot sim --wrench ft --tool default --output my-tool.toml",
    "hg guide --tool my-tool.toml",  # needs the tool file of the calibration before
    "hg calibrate --robot sim --wrench netft-sim",
    "hg calibrate --joint-stiffness -R profile=realistic -R twin.fixture=true --out "
    "runs/stiffness",
    "hg calibrate --servo-lag -R profile=realistic --out runs/servo-lag",
}


@dataclass(frozen=True)
class DocCommand:
    """A documented command: the file, its line and the text (continuations joined)."""

    path: Path
    line: int
    text: str

    @property
    def where(self) -> str:
        return f"{self.path.relative_to(ROOT)}:{self.line}"


def doc_commands(path: Path) -> list[DocCommand]:
    """The `hg` commands of ``path``'s sh, bash and console blocks, in order."""
    found: list[DocCommand] = []
    lines = path.read_text(encoding="utf-8").splitlines()
    in_block = False
    i = 0
    while i < len(lines):
        stripped = lines[i].strip()
        if stripped.startswith("```"):
            in_block = not in_block and stripped[3:].strip() in ("sh", "bash", "console")
            i += 1
            continue
        start = i
        text = stripped
        while in_block and text.endswith("\\") and i + 1 < len(lines):
            i += 1
            text = text[:-1].rstrip() + " " + lines[i].strip()
        i += 1
        text = text.removeprefix("$ ")
        if in_block and re.match(r"^(DISPLAY=\S+ )?(\.venv/bin/)?hg ", text):
            words = shlex.split(text, comments=True)
            found.append(DocCommand(path, start + 1, shlex.join(words)))
    return found


def free_tcp_port() -> int:
    with socket.socket(socket.AF_INET, socket.SOCK_STREAM) as s:
        s.bind(("127.0.0.1", 0))
        return int(s.getsockname()[1])


def _normal(text: str) -> str:
    """The command as the tables name it: without the .venv/bin/ of the hg."""
    return re.sub(r"(^|\s)\.venv/bin/hg ", r"\1hg ", text)


def _shortened(words: list[str]) -> list[str]:
    """An ``hg guide`` of at most FAST_DURATION_S of robot time."""
    if words[1] != "guide":
        return words
    if "--duration" in words:
        k = words.index("--duration") + 1
        words = [*words[:k], str(min(float(words[k]), FAST_DURATION_S)), *words[k + 1 :]]
        return words
    return [*words, "--duration", str(FAST_DURATION_S)]


def _workspace(tmp_path: Path) -> Path:
    for name in ("docs", "configs"):
        (tmp_path / name).symlink_to(ROOT / name)
    return tmp_path


def _env() -> dict[str, str]:
    return {k: v for k, v in os.environ.items() if k not in ("DISPLAY", "HG_CONFIG_PATH")}


def _on_free_ports(server: str, client: list[str], cwd: Path) -> tuple[list[str], list[str]]:
    """The pair on free ports instead of the documented ones (other tests may hold those)."""
    a, b = free_udp_port(), free_udp_port()
    words = shlex.split(server)
    if server == FRI_SIM:
        # the controller only rates the answers: a loaded 2-core machine answers late at
        # times (a late answer is timing, measured by benchmarks/fri_latency.py, not a
        # command that does not work), which the default policy rates below GOOD
        policy = cwd / "fri-sim-policy.toml"
        policy.write_text("abort_on_quality = false\n", encoding="utf-8")
        return (
            [*words, "--port", str(a), "--client-port", str(b), "--config", str(policy)],
            [*client, "-R", f"controller_port={a}", "-R", f"client_port={b}"],
        )
    http = free_tcp_port()
    swap = {"49152": str(a), "8080": str(http), "http_port=8080": f"http_port={http}"}
    return ([swap.get(w, w) for w in words], [*(swap.get(w, w) for w in client), "-W", f"port={a}"])


def _start(words: list[str], cwd: Path) -> subprocess.Popen[str]:
    """A background program, once it printed its first line (it listens then)."""
    proc = subprocess.Popen(
        [HG, *words[1:]],
        cwd=cwd,
        env=_env(),
        stdout=subprocess.PIPE,
        stderr=subprocess.STDOUT,
        text=True,
        stdin=subprocess.DEVNULL,
    )
    assert proc.stdout is not None
    first = proc.stdout.readline()
    assert first, f"`{shlex.join(words)}` ended before it started"
    return proc


def _stop(proc: subprocess.Popen[str]) -> None:
    if proc.poll() is None:
        proc.send_signal(signal.SIGINT)
    try:
        proc.communicate(timeout=30)
    except subprocess.TimeoutExpired:
        proc.kill()
        proc.communicate()


def _run(command: DocCommand, words: list[str], cwd: Path) -> None:
    env = _env()
    done = subprocess.run(
        [HG, *words[1:]],
        cwd=cwd,
        env=env,
        capture_output=True,
        text=True,
        timeout=900,
        stdin=subprocess.DEVNULL,
    )
    assert done.returncode == 0, (
        f"{command.where}: `{command.text}` exited with {done.returncode}:\n{done.stderr[-2000:]}"
    )


def _run_file(path: Path, tmp_path: Path, slow: bool) -> tuple[int, int]:
    """Run the file's commands (fast tier: the slow ones left out); (ran, skipped)."""
    cwd = _workspace(tmp_path)
    ran = skipped = 0
    server: tuple[str, subprocess.Popen[str] | None, list[str]] | None = None
    try:
        for command in doc_commands(path):
            text = _normal(command.text)
            if text in SKIPPED:
                skipped += 1
                continue
            if text in SLOW and not slow:
                continue
            if text in PAIRS:  # started with the next command
                server = (text, None, [])
                continue
            words = shlex.split(text)
            words = words if slow else _shortened(words)
            if server is not None:
                assert PAIRS[server[0]] == text, f"{command.where}: not the client of the pair"
                server_words, words = _on_free_ports(server[0], words, cwd)
                server = (server[0], _start(server_words, cwd), [])
                ran += 1
            _run(command, words, cwd)
            ran += 1
            if server is not None and server[1] is not None:
                _stop(server[1])
                server = None
    finally:
        if server is not None and server[1] is not None:
            _stop(server[1])
    return ran, skipped


WITH_COMMANDS = [p for p in DOCS if doc_commands(p)]
WITH_SLOW = [p for p in WITH_COMMANDS if any(_normal(c.text) in SLOW for c in doc_commands(p))]


def test_the_convention_finds_the_commands_and_every_table_entry_is_documented() -> None:
    commands = [_normal(c.text) for p in DOCS for c in doc_commands(p)]
    # a negative control of the extraction: the README's quick start is python3, not hg
    assert not any(c.startswith("python3") for c in commands)
    assert "hg evaluate report runs/precision runs/free -o runs/report" in commands
    stale = [c for c in (*SKIPPED, *SLOW) if c not in commands]
    assert not stale, f"no longer in the docs: {stale}"
    print(
        f"{len(commands)} documented hg commands: {len(SKIPPED)} skipped (hardware, a "
        f"plugin or a file of the reader's), {len(SLOW)} slow, "
        f"{len(commands) - len(SKIPPED) - len(SLOW)} fast"
    )
    assert all(PAIRS[server] in commands for server in PAIRS)


@pytest.mark.parametrize("path", WITH_COMMANDS, ids=lambda p: p.name)
def test_documented_commands_work(path: Path, tmp_path: Path) -> None:
    ran, skipped = _run_file(path, tmp_path, slow=False)
    print(f"{path.relative_to(ROOT)}: ran {ran} hg commands, skipped {skipped}")
    expected = [
        c
        for c in doc_commands(path)
        if _normal(c.text) not in SKIPPED and _normal(c.text) not in SLOW
    ]
    assert ran == len(expected)


@pytest.mark.slow
@pytest.mark.parametrize("path", WITH_SLOW, ids=lambda p: p.name)
def test_documented_commands_work_as_written(path: Path, tmp_path: Path) -> None:
    ran, skipped = _run_file(path, tmp_path, slow=True)
    print(f"{path.relative_to(ROOT)}: ran {ran} hg commands as written, skipped {skipped}")
    assert ran == len([c for c in doc_commands(path) if _normal(c.text) not in SKIPPED])


def test_a_command_that_fails_fails_the_test(tmp_path: Path) -> None:
    """The negative control: a documented command that does not work is reported."""
    doc = tmp_path / "broken.md"
    doc.write_text("```sh\nhg guide --mode nonsense\n```\n", encoding="utf-8")
    with pytest.raises(
        AssertionError,
        match=r"broken.md:2: `hg guide --mode nonsense` exited "
        r"with 2",
    ):
        global ROOT
        saved, ROOT = ROOT, tmp_path
        try:
            (tmp_path / "ws").mkdir()
            _run_file(doc, tmp_path / "ws", slow=False)
        finally:
            ROOT = saved
