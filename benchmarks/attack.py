"""Attack classes against the CLI, counted: mutated recordings, configs, tools and scenarios
through `hg evaluate path-error`, `hg evaluate report` and `hg guide`, each in a subprocess with
a deadline. Every result is one of: ok (exit 0, or the documented outcome), refused (non-zero
exit and one line on stderr, or a run that ended with its reason), traceback, hang (the
deadline passed) or several lines; a run also counts its lost recordings and the forged states
it accepted.

    .venv/bin/python benchmarks/attack.py [--seed 17] [--recordings 60] [--reports 8]
        [--guides 24] [--kills 0] [--fri 0] [--netft 0] [--folders 0] [-v]

The classes after ``--guides`` are off by default (they take minutes):

- ``--kills N``: SIGKILL, SIGTERM and SIGINT to `hg guide` (the simulated robot), at a random
  time or at the moment the recording grows (a block write). Documented: SIGKILL leaves an
  exact prefix of an uninterrupted run's recording (seed and scenario are the same; the two
  columns of wall-clock times are left out of the comparison); SIGTERM and SIGINT exit 130 with
  ``summary.json`` whose ``ticks`` are the recording's rows. Either way the recording is
  accepted by `hg evaluate path-error`; otherwise it is a lost recording.
- ``--fri N``: `hg guide --robot iiwa` (hands off) against `hg fri-sim`, through a relay on the
  controller's address that forwards both ways and injects, by kind: replayed monitoring
  messages (old datagrams as sent, or the current one with a counter 1025 ... 2^31 behind),
  counters out of the window ahead, stale counters (0 ... 1024 behind), garbage (random,
  truncated, oversized datagrams) and a flood from another port. Every forged message carries
  a measured A1 0.1 rad off the real one: a forged state taken shows in the recording as a
  jump of ``q_meas_1`` (counted as accepted).
- ``--netft N``: `hg guide --wrench netft` (hands off, ``max_missed_ticks = 10``) against
  `hg netft-sim` ("sensor only": no attack, the control), with a flood of RDT records
  (80 N along y) and garbage sent to the client's port from other ports; a forged record taken
  shows as ``raw_fy`` above 40 N in the recording.
- ``--folders N``: ``--out`` on a read-only file system, on a full one (a small tmpfs; needs
  root, else skipped) and two runs into one folder (the second while the first guides, and
  both started at once).

Prints one line per class and the totals; exit 1 if any traceback, hang, multi-line error,
lost recording or accepted forged state.
"""

from __future__ import annotations

import argparse
import collections
import contextlib
import dataclasses
import json
import random
import select
import signal
import socket
import subprocess
import sys
import tempfile
import threading
import time
import tomllib
from collections.abc import Iterator
from pathlib import Path

ROOT = Path(__file__).resolve().parent.parent
DEADLINE_S = 120
HOSTILE_NUMBERS = ["nan", "inf", "-inf", "1e308", "-1e308", "0", "-0", "1e-320", "", "x", "1,2"]
HOSTILE_VALUES = [
    "nan", "inf", "-inf", "1e308", "-1e308", "0", "-1", "1e-320", "true", '"x"', "[]",
    "[1e308, 1e308, 1e308]", "[nan, nan, nan]", "{}", "-0.0", "9" * 400,
]  # fmt: skip


HG = [sys.executable, "-m", "hgcli.cli.main"]


def _interrupt(sim: subprocess.Popen[str]) -> None:
    """Ctrl-C a simulator, as a user ends it; killed if it has not ended 15 s later."""
    sim.send_signal(signal.SIGINT)
    try:
        sim.wait(15)
    except subprocess.TimeoutExpired:
        sim.kill()
        sim.wait()


def hg(args: list[str], cwd: Path) -> tuple[str, str]:
    """Run ``hg args``; returns (class, first line of stderr)."""
    try:
        r = subprocess.run(
            [*HG, *args], capture_output=True, text=True, timeout=DEADLINE_S, cwd=cwd,
        )  # fmt: skip
    except subprocess.TimeoutExpired:
        return "hang", " ".join(args)
    return classify(r.returncode, r.stdout, r.stderr)


def classify(returncode: int, stdout: str, stderr: str) -> tuple[str, str]:
    """(class, what) of a finished ``hg``: ok, refused, traceback or several lines."""
    err = [line for line in stderr.splitlines() if line.strip()]
    errors = [line for line in err if not line.startswith(("hg: warning", "WARNING", "warning"))]
    if "Traceback" in stderr:
        return "traceback", stderr.strip().splitlines()[-1]
    if returncode == 0:
        return "ok", ""
    if returncode == 1 and "ended: " in stdout:  # a run that ended with its reason
        return "refused", next(x for x in stdout.splitlines() if x.startswith("ended: "))
    if len(errors) == 1:
        return "refused", errors[0]
    return "several lines", stderr.strip()[:200]


def mutate_recording(text: str, rng: random.Random) -> bytes:
    """One hostile variant of a recording's text."""
    lines = text.split("\n")
    kind = rng.choice(["number", "number", "bytes", "cut", "header", "row", "meta", "lines"])
    if kind == "number":
        for _ in range(rng.randint(1, 5)):
            k = rng.randrange(2, len(lines) - 1)
            cells = lines[k].split(",")
            cells[rng.randrange(len(cells))] = rng.choice(HOSTILE_NUMBERS)
            lines[k] = ",".join(cells)
    elif kind == "header":
        cols = lines[1].split(",")
        op = rng.choice(["drop", "dup", "rename", "swap"])
        i = rng.randrange(len(cols))
        if op == "drop":
            del cols[i]
        elif op == "dup":
            cols.insert(i, cols[i])
        elif op == "rename":
            cols[i] = "bogus"
        else:
            j = rng.randrange(len(cols))
            cols[i], cols[j] = cols[j], cols[i]
        lines[1] = ",".join(cols)
    elif kind == "row":
        k = rng.randrange(2, len(lines) - 1)
        op = rng.choice(["short", "long", "empty", "comment", "dup"])
        if op == "short":
            lines[k] = ",".join(lines[k].split(",")[:-3])
        elif op == "long":
            lines[k] += ",1.0"
        elif op == "empty":
            lines[k] = ""
        elif op == "comment":
            lines[k] = "# " + lines[k]
        else:
            lines.insert(k, lines[k])
    elif kind == "meta":
        lines[0] = rng.choice([
            "# hgcli-recording v1 {", "# hgcli-recording v2 {}", "# hgcli-recording v1 []",
            '# hgcli-recording v1 {"joints": 5}', "# hgcli-recording v1 " + "[" * 5000,
            "# something else",
        ])  # fmt: skip
    elif kind == "lines":
        k = rng.randrange(2, len(lines) - 1)
        lines = lines[:k] if rng.random() < 0.5 else lines[:2] + lines[k:]
    data = "\n".join(lines).encode()
    if kind == "bytes":
        b = bytearray(data)
        for _ in range(rng.randint(1, 20)):
            b[rng.randrange(len(b))] = rng.randrange(256)
        data = bytes(b)
    elif kind == "cut":
        data = data[: rng.randrange(len(data))]
    return data


def leaves(table: dict, prefix: tuple = ()) -> list[tuple]:
    out = []
    for k, v in table.items():
        if isinstance(v, dict):
            out += leaves(v, (*prefix, k))
        else:
            out.append((*prefix, k))
    return out


def mutate_toml(text: str, rng: random.Random) -> str:
    """A TOML file with one to three leaves set to hostile values, or one dropped."""
    data = tomllib.loads(text)
    out = text
    for path in rng.sample(leaves(data), min(len(leaves(data)), rng.randint(1, 3))):
        key = path[-1]
        # replace the line ``key = ...`` (the shipped files have one value per line)
        new = []
        for line in out.splitlines():
            if line.split("=")[0].strip() == key and "=" in line:
                value = rng.choice(HOSTILE_VALUES)
                line = "" if rng.random() < 0.15 else f"{key} = {value}"
            new.append(line)
        out = "\n".join(new) + "\n"
    return out


# --- kills, networks and folders: runs of `hg guide` attacked while they run -------------------


@dataclasses.dataclass
class Outcome:
    """One attacked run: its class (as :func:`classify`), what, and what it lost or took."""

    kind: str
    what: str = ""
    lost: int = 0  # recordings lost: missing, refused by `hg evaluate`, not the documented rows
    accepted: int = 0  # forged states (or records) the run took


class Run:
    """``hg guide ...`` started in the background, its output in files beside ``out``."""

    def __init__(self, args: list[str], out: Path, cwd: Path = ROOT, log: str = "") -> None:
        self.out = out
        self.log = out.parent / f"{log or out.name}.stdout"
        self.err = out.parent / f"{log or out.name}.stderr"
        with open(self.log, "wb") as so, open(self.err, "wb") as se:
            self.proc = subprocess.Popen(
                [*HG, "guide", "--out", str(out), *args],
                cwd=cwd,
                stdout=so,
                stderr=se,
                stdin=subprocess.DEVNULL,
            )

    def rows(self) -> int:
        """Whole rows in the recording so far (the two header lines left out)."""
        try:
            data = (self.out / "recording.csv").read_bytes()
        except OSError:
            return 0
        return max(0, data.count(b"\n") - 2)

    def wait_rows(self, n: int = 1, timeout: float = DEADLINE_S) -> bool:
        deadline = time.monotonic() + timeout
        while self.proc.poll() is None and time.monotonic() < deadline:
            if self.rows() >= n:
                return True
            time.sleep(0.02)
        return self.rows() >= n

    def finish(self, timeout: float = DEADLINE_S) -> Outcome | None:
        """Wait for the end; an Outcome "hang" (and the process killed) if it does not come."""
        try:
            self.proc.wait(timeout)
        except subprocess.TimeoutExpired:
            self.kill()
            return Outcome("hang", f"{self.out.name}: no exit {timeout:.0f} s after")
        return None

    def kill(self) -> None:
        if self.proc.poll() is None:
            self.proc.kill()
            self.proc.wait()

    def result(self) -> tuple[str, str]:
        return classify(
            self.proc.returncode,
            self.log.read_text(errors="replace"),
            self.err.read_text(errors="replace"),
        )

    def summary(self) -> dict | None:
        try:
            return json.loads((self.out / "summary.json").read_text(encoding="utf-8"))
        except (OSError, ValueError):
            return None


def evaluate_accepts(recording: Path) -> bool:
    """Whether `hg evaluate path-error` takes the recording (exit 0)."""
    if not recording.is_file():
        return False
    try:
        r = subprocess.run(
            [*HG, "evaluate", "path-error", str(recording), "--json"],
            capture_output=True,
            timeout=DEADLINE_S,
            cwd=ROOT,
        )
    except subprocess.TimeoutExpired:
        return False
    return r.returncode == 0


def lost_recording(run: Run) -> int:
    """1 if ``run`` guided (rows in its recording, or an exit that says it ran) and its
    recording is not whole: refused by `hg evaluate path-error`, or not the summary's ticks."""
    rec = run.out / "recording.csv"
    rows = run.rows()
    if rows == 0:
        return int(run.proc.returncode in (0, 130))
    summary = run.summary()
    ticks = None if summary is None else summary.get("ticks")
    return int(ticks != rows or not evaluate_accepts(rec))


def _rows_without_clock(lines: list[bytes]) -> list[bytes]:
    """Data rows without ``tick_compute`` and ``tick_period`` (wall-clock, not reproducible)."""
    out = []
    for line in lines:
        cells = line.split(b",")
        out.append(b",".join(cells[:1] + cells[3:]))
    return out


def column(recording: Path, name: str) -> list[float]:
    """One column of a recording, as floats (a row it cannot read ends the list)."""
    try:
        lines = recording.read_text(encoding="utf-8", errors="replace").splitlines()
    except OSError:
        return []
    if len(lines) < 2 or name not in lines[1].split(","):
        return []
    i = lines[1].split(",").index(name)
    out = []
    for line in lines[2:]:
        try:
            out.append(float(line.split(",")[i]))
        except (IndexError, ValueError):
            break
    return out


KILL_ARGS = ["--operator", "back-and-forth", "--rerun", "off", "--duration", "30"]


def kill_attacks(n: int, tmp: Path, rng: random.Random, note) -> None:  # type: ignore[no-untyped-def]
    """SIGKILL, SIGTERM and SIGINT into `hg guide`, at a random time or into a block write."""
    ref = Run(KILL_ARGS, tmp / "kill-ref")
    bad = ref.finish(600.0)  # 30 s of robot time: minutes on a loaded machine
    assert bad is None and ref.proc.returncode == 0, (ref.proc.returncode, ref.result())
    ref_rows = _rows_without_clock((ref.out / "recording.csv").read_bytes().split(b"\n")[2:-1])
    signals = [signal.SIGKILL, signal.SIGTERM, signal.SIGINT]
    for i in range(n):
        sig = signals[i % 3]
        into_write = i % 2 == 1
        klass = f"kill {sig.name} {'into a block write' if into_write else 'at a random time'}"
        run = Run(KILL_ARGS, tmp / f"kill{i}")
        if not run.wait_rows(1):
            run.kill()
            note(klass, Outcome(*run.result(), lost=1))
            continue
        time.sleep(rng.uniform(0.0, 4.0))
        if into_write:  # the moment the file grows: the loop is in (or just out of) its write
            path = run.out / "recording.csv"
            size = path.stat().st_size
            deadline = time.monotonic() + 5.0
            while path.stat().st_size == size and time.monotonic() < deadline:
                time.sleep(0.0002)
        run.proc.send_signal(sig)
        hung = run.finish(60.0)
        if hung is not None:
            note(klass, hung)
            continue
        rec = run.out / "recording.csv"
        data = rec.read_bytes() if rec.is_file() else b""
        lines = data.split(b"\n")
        whole = lines[2:-1]  # after the header lines; the last piece is cut or empty
        if sig == signal.SIGKILL:
            kind, what = ("ok", "") if run.proc.returncode == -signal.SIGKILL else run.result()
            prefix = _rows_without_clock(whole) == ref_rows[: len(whole)]
            lost = int(not prefix or not evaluate_accepts(rec))
            what = what or f"{len(whole)} rows, {'a' if prefix else 'NOT a'} prefix"
        else:
            summary = run.summary()
            kind, what = run.result()
            if run.proc.returncode == 130 and summary is not None:
                kind = "ok"
            ticks = summary.get("ticks") if summary else None
            accepted_by_evaluate = evaluate_accepts(rec)
            lost = int(data[-1:] != b"\n" or ticks != len(whole) or not accepted_by_evaluate)
            what = (
                f"{what}; exit {run.proc.returncode}, {len(whole)} rows, summary {ticks} ticks, "
                f"evaluate {'accepts' if accepted_by_evaluate else 'refuses'} it"
            )
        note(klass, Outcome(kind, what, lost=lost))


def free_udp_port() -> int:
    with socket.socket(socket.AF_INET, socket.SOCK_DGRAM) as s:
        s.bind(("127.0.0.1", 0))
        return int(s.getsockname()[1])


def _udp(port: int = 0) -> socket.socket:
    s = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
    s.bind(("127.0.0.1", port))
    return s


class FriRelay(threading.Thread):
    """Stands at the controller's address between `hg guide` and `hg fri-sim`: forwards every
    datagram both ways and injects forged monitoring messages of one ``kind`` every ``every_s``
    once the overlay is active (COMMANDING_ACTIVE)."""

    KINDS = ("relay only", "replay", "out_of_window", "stale", "garbage", "foreign flood")

    def __init__(
        self, kind: str, client_port: int, sim_port: int, rng: random.Random, every_s: float = 0.02
    ) -> None:
        super().__init__(daemon=True)
        from hg_iiwa import codec  # the project's own FRI codec: forged messages are valid

        self.codec = codec
        self.kind, self.rng, self.every_s = kind, rng, every_s
        self.to_client = _udp()  # the controller's address as the client sees it
        self.to_sim = _udp()  # the client's address as the simulator sees it
        self.foreign = _udp()
        self.client = ("127.0.0.1", client_port)
        self.sim = ("127.0.0.1", sim_port)
        self.history: list[bytes] = []
        self.injected = collections.Counter()
        self.stop = threading.Event()
        self.last_answer = 0.0

    @property
    def controller_port(self) -> int:
        return int(self.to_client.getsockname()[1])

    @property
    def client_side_port(self) -> int:
        return int(self.to_sim.getsockname()[1])

    def _forged(self, datagram: bytes, sequence_shift: int) -> bytes:
        framing = self.codec.sniff_framing(datagram)
        m = self.codec.decode_monitoring(datagram, framing)
        q = None if m.q_measured is None else m.q_measured.copy()
        if q is not None:
            q[0] += 0.1
        forged = dataclasses.replace(
            m, sequence=(m.sequence + sequence_shift) % 2**32, q_measured=q
        )
        return self.codec.encode_monitoring(forged, framing)

    def _inject(self, newest: bytes) -> None:
        rng, kind = self.rng, self.kind
        if kind == "replay":
            if len(self.history) > 1100 and rng.random() < 0.5:  # a datagram as it was sent
                self.to_client.sendto(
                    self.history[-rng.randint(1026, len(self.history))], self.client
                )
                self.injected["replay (as sent)"] += 1
            else:
                shift = -rng.choice([1025, 1026, 5000, 2**20, 2**31 - 1])
                self.to_client.sendto(self._forged(newest, shift), self.client)
                self.injected["replay (counter behind)"] += 1
        elif kind == "out_of_window":
            shift = rng.choice([1025, 1026, 4096, 2**20, 2**31 - 1, 2**31])
            self.to_client.sendto(self._forged(newest, shift), self.client)
            self.injected["out_of_window"] += 1
        elif kind == "stale":
            self.to_client.sendto(self._forged(newest, -rng.randint(0, 1024)), self.client)
            self.injected["stale"] += 1
        elif kind == "garbage":
            how = rng.choice(["random", "truncated", "oversized", "empty"])
            if how == "random":
                data = rng.randbytes(rng.randint(1, 1500))
            elif how == "truncated":
                data = newest[: rng.randrange(len(newest))]
            elif how == "oversized":
                data = newest + rng.randbytes(rng.randint(1, 3000))
            else:
                data = b""
            self.to_client.sendto(data, self.client)
            self.injected[f"garbage ({how})"] += 1
        elif kind == "foreign flood":  # the next counter, that would be taken from the peer
            for _ in range(50):
                self.foreign.sendto(self._forged(newest, 1), self.client)
            self.injected["foreign"] += 50

    def run(self) -> None:
        from hg_iiwa.messages import SessionState

        active = SessionState.COMMANDING_ACTIVE
        next_at = 0.0
        socks = [self.to_client, self.to_sim]
        while not self.stop.is_set():
            ready, _, _ = select.select(socks, [], [], 0.05)
            for s in ready:
                try:
                    data, sender = s.recvfrom(65536)
                except OSError:
                    continue
                if s is self.to_sim:  # from the simulator: to the client
                    self.to_client.sendto(data, self.client)
                    self.history.append(data)
                    now = time.monotonic()
                    if now < next_at:
                        continue
                    try:
                        m = self.codec.decode_monitoring(data, self.codec.sniff_framing(data))
                    except Exception:  # noqa: BLE001
                        continue
                    if m.session_state == active and self.kind != "relay only":
                        self._inject(data)
                        next_at = now + self.every_s
                elif sender == self.client:  # the client's answer: to the simulator
                    self.last_answer = time.monotonic()
                    self.to_sim.sendto(data, self.sim)
        for s in (self.to_client, self.to_sim, self.foreign):
            s.close()


FRI_SIM_CONFIG = """\
overlay_start_s = 0.05
close_after_s = 0.2
lockstep = true             # the simulated robot does not depend on this loaded machine's
abort_on_quality = false    # scheduling, and a late answer does not end the overlay
[quality]   # a loaded 2-core machine: tolerant, as the tests' simulator
window = 100
good = 0.5
fair = 0.3
max_consecutive_misses = 40
"""


def fri_attacks(n: int, tmp: Path, rng: random.Random, note) -> None:  # type: ignore[no-untyped-def]
    """`hg guide --robot iiwa` against `hg fri-sim` through a forging relay, n runs per kind."""
    sim_cfg = tmp / "fri-sim.toml"
    sim_cfg.write_text(FRI_SIM_CONFIG, encoding="utf-8")
    for i in range(n * len(FriRelay.KINDS)):
        kind = FriRelay.KINDS[i % len(FriRelay.KINDS)]
        klass = f"FRI {kind}"
        client_port, sim_port = free_udp_port(), free_udp_port()
        relay = FriRelay(kind, client_port, sim_port, rng)
        with open(tmp / f"fri{i}.sim.log", "wb") as log:
            sim = subprocess.Popen(
                [
                    *HG,
                    "fri-sim",
                    "--port",
                    str(sim_port),
                    "--client-port",
                    str(relay.client_side_port),
                    "--send-period",
                    "5",
                    "--operator",  # hands off: with the paper's push the joint-torque loop
                    "none",  # oscillated up to 108 N on the loaded machine, relay or not
                    "--config",
                    str(sim_cfg),
                    "--duration",
                    "90",
                    "--seed",
                    str(i),
                ],
                cwd=ROOT,
                stdout=log,
                stderr=subprocess.STDOUT,
                stdin=subprocess.DEVNULL,
            )
        relay.start()
        run = Run(
            [
                "--robot",
                "iiwa",
                "--wrench",
                "joint-torque",
                "--rerun",
                "off",
                "--no-tool-check",  # not what is attacked: the whole overlay is recorded
                "--duration",
                "8",
                "-R",
                "controller_host=127.0.0.1",
                "-R",
                f"controller_port={relay.controller_port}",
                "-R",
                f"client_port={client_port}",
            ],
            tmp / f"fri{i}",
        )
        hung = run.finish()
        relay.stop.set()
        relay.join(5)
        with contextlib.suppress(subprocess.TimeoutExpired):
            sim.wait(15)
        if sim.poll() is None:
            _interrupt(sim)
        if hung is not None:
            note(klass, hung)
            continue
        kind_, what = run.result()
        summary = run.summary() or {}
        rec = run.out / "recording.csv"
        q1 = column(rec, "q_meas_1")
        jumps = sum(1 for a, b in zip(q1, q1[1:], strict=False) if b - a > 0.05)
        dropped = (summary.get("status", {}).get("robot", {}) or {}).get("dropped", {})
        lost = lost_recording(run)
        what = (what or summary.get("reason", "")) + (
            f"; injected {dict(relay.injected)}; dropped {dropped}; q jumps {jumps}"
        )
        note(klass, Outcome(kind_, what, lost=lost, accepted=jumps))


NETFT_KINDS = ("sensor only", "foreign flood", "foreign garbage")


def _client_udp_port(pid: int, not_port: int, timeout: float = 60.0) -> int | None:
    """The UDP port `hg guide` (pid) receives the sensor's records on."""
    import psutil

    deadline = time.monotonic() + timeout
    while time.monotonic() < deadline:
        try:
            conns = psutil.Process(pid).net_connections(kind="udp4")
        except psutil.Error:
            return None
        ports = [c.laddr.port for c in conns if c.laddr and c.laddr.port != not_port]
        if ports:
            return int(ports[0])
        time.sleep(0.05)
    return None


def netft_attacks(n: int, tmp: Path, rng: random.Random, note) -> None:  # type: ignore[no-untyped-def]
    """`hg guide --wrench netft` against `hg netft-sim`, flooded from other ports."""
    from hg_netft.codec import Record, encode_record

    for i in range(n * len(NETFT_KINDS)):
        kind = NETFT_KINDS[i % len(NETFT_KINDS)]
        klass = f"Net F/T {kind}"
        port, http_port = free_udp_port(), free_udp_port()
        with open(tmp / f"netft{i}.sim.log", "wb") as log:
            sim = subprocess.Popen(
                [
                    *HG,
                    "netft-sim",
                    "--port",
                    str(port),
                    "--http-port",
                    str(http_port),
                    "--force",
                    "0,0,11.772",
                    "--duration",
                    "90",
                    "--seed",
                    str(i),
                ],
                cwd=ROOT,
                stdout=log,
                stderr=subprocess.STDOUT,
                stdin=subprocess.DEVNULL,
            )
        time.sleep(1.0)
        run = Run(
            [
                "--wrench",
                "netft",
                "--rate",
                "250",
                "--operator",
                "none",
                "--rerun",
                "off",
                "--duration",
                "6",
                "-W",
                "host=127.0.0.1",
                "-W",
                f"port={port}",
                "-W",
                f"http_port={http_port}",
                "-W",  # the loaded machine misses a record now and then, attack or not: the
                "max_missed_ticks=10",  # runs last their 6 s (the default ended some at once)
            ],
            tmp / f"netft{i}",
        )
        target = _client_udp_port(run.proc.pid, port)
        sent = 0
        with _udp() as attacker:
            seq = 1
            while target is not None and run.proc.poll() is None and kind != "sensor only":
                for _ in range(20):
                    if kind == "foreign flood":  # 80 N along y, the next counters
                        counts = (0, 80_000_000, 11_772_000, 0, 0, 0)
                        data = b"".join(
                            encode_record(Record(seq + k, seq + k, 0, counts))
                            for k in range(rng.randint(1, 4))
                        )
                        seq += 4
                    else:
                        data = rng.randbytes(rng.choice([0, 1, 35, 36, 37, 72, 1441, 2000]))
                    with contextlib.suppress(OSError):
                        attacker.sendto(data, ("127.0.0.1", target))
                        sent += 1
                time.sleep(0.005)
        hung = run.finish()
        _interrupt(sim)
        if hung is not None:
            note(klass, hung)
            continue
        kind_, what = run.result()
        summary = run.summary() or {}
        rec = run.out / "recording.csv"
        fy = column(rec, "raw_fy")
        taken = sum(1 for f in fy if abs(f) > 40.0)
        wrench = summary.get("status", {}).get("wrench", {}) or {}
        lost = lost_recording(run)
        what = (what or summary.get("reason", "")) + (
            f"; sent {sent} to port {target}; foreign {wrench.get('foreign')}; "
            f"rows with |Fy| > 40 N {taken}; path {summary.get('path_length_mm', 0):.2f} mm"
        )
        note(klass, Outcome(kind_, what, lost=lost, accepted=taken))


@contextlib.contextmanager
def tmpfs(path: Path, size: str, readonly: bool = False) -> Iterator[bool]:
    """A tmpfs of ``size`` at ``path`` (root only); yields whether it is mounted."""
    path.mkdir(parents=True, exist_ok=True)
    opts = f"size={size}" + (",ro" if readonly else "")
    mounted = (
        subprocess.run(
            ["mount", "-t", "tmpfs", "-o", opts, "tmpfs", str(path)], capture_output=True
        ).returncode
        == 0
    )
    try:
        yield mounted
    finally:
        if mounted:
            subprocess.run(["umount", str(path)], capture_output=True)


FOLDER_ARGS = ["--operator", "back-and-forth", "--rerun", "off"]


def folder_attacks(n: int, tmp: Path, rng: random.Random, note) -> None:  # type: ignore[no-untyped-def]
    """--out on a read-only or full file system; two runs into one folder."""
    for i in range(n):
        # read-only: the folder to create in it, and the mount point itself
        with tmpfs(tmp / f"ro{i}", "1m", readonly=True) as mounted:
            if mounted:
                for out in (tmp / f"ro{i}" / "run", tmp / f"ro{i}"):
                    r = hg(["guide", "--out", str(out), *FOLDER_ARGS, "--duration", "0.5"], tmp)
                    note("--out read-only", Outcome(*r))
        # full: the recording does not fit, or only the summary does not
        size = rng.choice(["64k", "256k", "600k", "1200k"])
        with tmpfs(tmp / f"full{i}", size) as mounted:
            if mounted:
                run = Run([*FOLDER_ARGS, "--duration", "4"], tmp / f"full{i}" / "run")
                hung = run.finish()
                if hung is not None:
                    note("--out on a full disk", hung)
                else:
                    rec = run.out / "recording.csv"
                    rows = len(column(rec, "t"))
                    kind, what = run.result()
                    ok = run.proc.returncode == 1 and "No space left" in run.log.read_text()
                    # what was written is kept: a whole number of rows the evaluation takes
                    lost = int(rec.exists() and rows > 0 and not evaluate_accepts(rec))
                    note(
                        "--out on a full disk",
                        Outcome(
                            "refused" if ok else kind,
                            f"tmpfs {size}: {rows} rows kept; {what}",
                            lost=lost,
                        ),
                    )
        # two runs into one folder: the second while the first guides
        out = tmp / f"two{i}"
        first = Run([*FOLDER_ARGS, "--duration", "5"], out)
        first.wait_rows(1)
        second = hg(["guide", "--out", str(out), *FOLDER_ARGS, "--duration", "1"], tmp)
        hung = first.finish()
        if hung is not None:
            note("two runs into one folder (second while the first guides)", hung)
        else:
            lost = int(first.proc.returncode != 0 or lost_recording(first) or first.rows() == 0)
            note(
                "two runs into one folder (second while the first guides)",
                Outcome(second[0], second[1], lost=lost),
            )
        # both at once: exactly one runs, the other is refused, the one recording is whole
        out = tmp / f"both{i}"
        runs = [Run([*FOLDER_ARGS, "--duration", "1"], out, log=f"both{i}.{k}") for k in (1, 2)]
        hangs = [r.finish() for r in runs]
        klass = "two runs into one folder (both started at once)"
        if any(hangs):
            note(klass, next(h for h in hangs if h))
            continue
        codes = sorted(r.proc.returncode for r in runs)
        results = [r.result() for r in runs]
        lost = int(codes != [0, 2] or lost_recording(runs[0]) or runs[0].rows() == 0)
        worst = next((x for x in results if x[0] not in ("ok", "refused")), None)
        note(klass, Outcome(*(worst or ("ok", f"exit codes {codes}")), lost=lost))


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--seed", type=int, default=17)
    ap.add_argument("--recordings", type=int, default=60)
    ap.add_argument("--reports", type=int, default=8)
    ap.add_argument("--guides", type=int, default=24)
    ap.add_argument("--kills", type=int, default=0, help="kills of hg guide (SIGKILL/TERM/INT)")
    ap.add_argument("--fri", type=int, default=0, help="FRI runs per kind of forged datagram")
    ap.add_argument("--netft", type=int, default=0, help="Net F/T runs per kind of flood")
    ap.add_argument("--folders", type=int, default=0, help="rounds of read-only/full/shared --out")
    ap.add_argument("--keep", metavar="DIR", help="work in DIR (kept) instead of a temporary one")
    ap.add_argument("-v", "--verbose", action="store_true", help="print every result")
    args = ap.parse_args()
    rng = random.Random(args.seed)
    counts: dict[str, collections.Counter] = collections.defaultdict(collections.Counter)
    bad: list[str] = []

    def note(klass: str, result: tuple[str, str] | Outcome) -> None:
        r = result if isinstance(result, Outcome) else Outcome(*result)
        counts[klass][r.kind] += 1
        counts[klass]["lost recording"] += r.lost
        counts[klass]["accepted forged"] += r.accepted
        if args.verbose:
            print(
                f"{klass}: {r.kind}: {r.what}"
                + (f" LOST {r.lost}" if r.lost else "")
                + (f" ACCEPTED {r.accepted}" if r.accepted else ""),
                flush=True,
            )
        if r.kind in ("traceback", "hang", "several lines") or r.lost or r.accepted:
            bad.append(f"{klass}: {r.kind}: {r.what} (lost {r.lost}, accepted {r.accepted})")

    if args.keep:
        Path(args.keep).mkdir(parents=True, exist_ok=True)
    where = contextlib.nullcontext(args.keep) if args.keep else tempfile.TemporaryDirectory()
    with where as tmp_name:
        tmp = Path(tmp_name)
        base = ["--rerun", "off", "--duration", "0.3"]
        r = hg(["guide", "--out", str(tmp / "base"), *base], ROOT)
        assert r[0] == "ok", r
        text = (tmp / "base" / "recording.csv").read_text(encoding="utf-8")
        for i in range(args.recordings):
            path = tmp / f"rec{i}.csv"
            path.write_bytes(mutate_recording(text, rng))
            extra = ["--json"] if i % 2 else []
            note(
                "recording -> evaluate path-error",
                hg(["evaluate", "path-error", str(path), *extra], tmp),
            )
        for i in range(args.reports):
            path = tmp / f"rep{i}.csv"
            path.write_bytes(mutate_recording(text, rng))
            note(
                "recording -> evaluate report",
                hg(
                    [
                        "evaluate",
                        "report",
                        str(path),
                        "-o",
                        str(tmp / f"report{i}"),
                        "--rerun",
                        "off",
                    ],
                    tmp,
                ),
            )
        shipped = {
            "--config": (ROOT / "configs" / "guide.toml").read_text(encoding="utf-8"),
            "--tool": (ROOT / "configs" / "tools" / "default.toml").read_text(encoding="utf-8"),
            "--operator": (ROOT / "configs" / "scenarios" / "paper.toml").read_text(
                encoding="utf-8"
            ),
        }
        for i in range(args.guides):
            option = list(shipped)[i % len(shipped)]
            path = tmp / f"g{i}.toml"
            path.write_text(mutate_toml(shipped[option], rng), encoding="utf-8")
            note(
                f"{option} mutant -> guide",
                hg(["guide", option, str(path), "--out", str(tmp / f"run{i}"), *base], tmp),
            )
        if args.kills:
            kill_attacks(args.kills, tmp, rng, note)
        if args.fri:
            fri_attacks(args.fri, tmp, rng, note)
        if args.netft:
            netft_attacks(args.netft, tmp, rng, note)
        if args.folders:
            folder_attacks(args.folders, tmp, rng, note)
    total: collections.Counter = collections.Counter()
    extra = ("lost recording", "accepted forged")
    for klass, c in counts.items():
        total.update(c)
        runs = sum(v for k, v in c.items() if k not in extra)
        print(
            f"{klass}: {runs} runs: "
            + ", ".join(f"{k} {v}" for k, v in sorted(c.items()) if k not in extra or v)
        )
    runs = sum(v for k, v in total.items() if k not in extra)
    print(
        f"total: {runs} runs: ok {total['ok']}, refused in one line "
        f"{total['refused']}, tracebacks {total['traceback']}, hangs {total['hang']}, "
        f"several lines {total['several lines']}, lost recordings {total['lost recording']}, "
        f"accepted forged states {total['accepted forged']}"
    )
    for line in bad:
        print("  " + line)
    return 1 if bad else 0


if __name__ == "__main__":
    sys.exit(main())
