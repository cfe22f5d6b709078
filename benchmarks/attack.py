"""Attack classes against the CLI, counted: mutated recordings, configs, tools and scenarios
through `hg evaluate path-error`, `hg evaluate report` and `hg guide`, each in a subprocess with
a deadline. Every result is one of: ok (exit 0), refused (non-zero exit and one line on stderr,
or a run that ended with its reason), traceback, hang (the deadline passed) or several lines.

    .venv/bin/python benchmarks/attack.py [--seed 17] [--recordings 60] [--reports 8]
        [--guides 24] [-v]

Prints one line per class and the totals; exit 1 if any traceback, hang or multi-line error.
"""

from __future__ import annotations

import argparse
import collections
import random
import subprocess
import sys
import tempfile
import tomllib
from pathlib import Path

ROOT = Path(__file__).resolve().parent.parent
DEADLINE_S = 120
HOSTILE_NUMBERS = ["nan", "inf", "-inf", "1e308", "-1e308", "0", "-0", "1e-320", "", "x", "1,2"]
HOSTILE_VALUES = [
    "nan", "inf", "-inf", "1e308", "-1e308", "0", "-1", "1e-320", "true", '"x"', "[]",
    "[1e308, 1e308, 1e308]", "[nan, nan, nan]", "{}", "-0.0", "9" * 400,
]  # fmt: skip


def hg(args: list[str], cwd: Path) -> tuple[str, str]:
    """Run ``hg args``; returns (class, first line of stderr)."""
    try:
        r = subprocess.run(
            [sys.executable, "-m", "hgcli.cli.main", *args],
            capture_output=True, text=True, timeout=DEADLINE_S, cwd=cwd,
        )  # fmt: skip
    except subprocess.TimeoutExpired:
        return "hang", " ".join(args)
    err = [line for line in r.stderr.splitlines() if line.strip()]
    errors = [line for line in err if not line.startswith(("hg: warning", "WARNING", "warning"))]
    if "Traceback" in r.stderr:
        return "traceback", r.stderr.strip().splitlines()[-1]
    if r.returncode == 0:
        return "ok", ""
    if r.returncode == 1 and "ended: " in r.stdout:  # a run that ended with its reason
        return "refused", next(x for x in r.stdout.splitlines() if x.startswith("ended: "))
    if len(errors) == 1:
        return "refused", errors[0]
    return "several lines", r.stderr.strip()[:200]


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


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--seed", type=int, default=17)
    ap.add_argument("--recordings", type=int, default=60)
    ap.add_argument("--reports", type=int, default=8)
    ap.add_argument("--guides", type=int, default=24)
    ap.add_argument("-v", "--verbose", action="store_true", help="print every result")
    args = ap.parse_args()
    rng = random.Random(args.seed)
    counts: dict[str, collections.Counter] = collections.defaultdict(collections.Counter)
    bad: list[str] = []

    def note(klass: str, result: tuple[str, str]) -> None:
        counts[klass][result[0]] += 1
        if args.verbose:
            print(f"{klass}: {result[0]}: {result[1]}", flush=True)
        if result[0] in ("traceback", "hang", "several lines"):
            bad.append(f"{klass}: {result[0]}: {result[1]}")

    with tempfile.TemporaryDirectory() as tmp_name:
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
    total: collections.Counter = collections.Counter()
    for klass, c in counts.items():
        total.update(c)
        print(
            f"{klass}: {sum(c.values())} runs: "
            + ", ".join(f"{k} {v}" for k, v in sorted(c.items()))
        )
    print(
        f"total: {sum(total.values())} runs: ok {total['ok']}, refused in one line "
        f"{total['refused']}, tracebacks {total['traceback']}, hangs {total['hang']}, "
        f"several lines {total['several lines']}"
    )
    for line in bad:
        print("  " + line)
    return 1 if bad else 0


if __name__ == "__main__":
    sys.exit(main())
