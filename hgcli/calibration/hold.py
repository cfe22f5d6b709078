"""What `hg calibrate --joint-stiffness` and `--servo-lag` share: the robot they run on, and the
guide config they write.

Each identifies ``[hold]`` values of the control law on the robot (the joints' stiffness with
the tool clamped, :mod:`.stiffness`; the servos' lag with it free, :mod:`.servolag`) and writes
a guide config that is the one it started from with those values set: comments kept, the
identification's table on top as comments, the whole file checked as a guide config before it
is written (atomically), and ``report.txt`` / ``report.json`` beside it in the run folder.
Nothing is written when the identification fails, and a run folder it made stays absent.
"""

from __future__ import annotations

import contextlib
import datetime as _dt
import json
import os
import tempfile
import tomllib
from collections.abc import Callable, Iterable
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any, TypeVar

from hgcli import loop
from hgcli.config import GuideConfig, ToolConfig
from hgcli.kinematics import Kinematics
from hgcli.plugin_api import PluginContext, RobotDriver, WrenchSource

R = TypeVar("R")

#: significant digits of an identified value written into a guide config
DIGITS = 5


@dataclass(frozen=True)
class Bench:
    """The robot and wrench source an identification runs on, and how they are opened.

    Attributes:
        robot, wrench: the plugins' names.
        tool: the mounted tool.
        robot_options, wrench_options: the plugins' options (on a simulator, e.g. whether the
            tool is clamped).
        seed: the simulator's seed.
        period: the control period [s]; None: the guide config's rate.
    """

    robot: str
    wrench: str
    tool: ToolConfig
    robot_options: dict[str, Any] = field(default_factory=dict)
    wrench_options: dict[str, Any] = field(default_factory=dict)
    seed: int = 0
    period: float | None = None


def on_robot(
    bench: Bench,
    guide: GuideConfig,
    run: Callable[[RobotDriver, WrenchSource, Kinematics, float], R],
) -> R:
    """Open the bench's robot and wrench plugins (the heap collected before),
    ``run(robot, source, kinematics, period)`` on them, close them, and return its result with
    the robot's joint names set (``result.joint_names``)."""
    from hgcli import session

    period = 1.0 / guide.rate_hz if bench.period is None else bench.period
    context = PluginContext(tool=bench.tool, period=period, seed=bench.seed)
    plugins = session.make_plugins(bench.robot, bench.wrench, context, bench.robot_options,
                                   bench.wrench_options)  # fmt: skip
    kinematics = session.make_kinematics(bench.tool, plugins.robot.model_path)
    with loop.frozen_heap(), plugins.robot, plugins.source:  # collected before the robot opens
        result = run(plugins.robot, plugins.source, kinematics, context.period)
        result.joint_names = tuple(plugins.robot.robot_model.joint_names)  # type: ignore[attr-defined]
        return result


def rounded(values: Iterable[float]) -> list[float]:
    """``values`` to :data:`DIGITS` significant digits, as the guide config holds them."""
    return [float(f"{float(v):.{DIGITS}g}") for v in values]


def hold_line(key: str, values: Iterable[float], unit: str, how: str) -> str:
    """One ``[hold]`` line: ``key = [values]  # [unit], how``, the values :func:`rounded`."""
    return f"{key} = [{', '.join(str(v) for v in rounded(values))}]  # [{unit}], {how}"


def with_hold_values(base_text: str, lines: dict[str, str], header: str) -> str:
    """``base_text`` (a guide config's TOML, comments kept) with the ``[hold]`` keys of
    ``lines`` set to their lines (replaced where the table has them, added to it where not, a
    table added where there is none), and ``header`` (comment lines) on top."""
    table, written, out = None, set(), []

    def rest_of_hold() -> list[str]:
        todo = [line for key, line in lines.items() if key not in written]
        written.update(lines)
        return todo

    for text in base_text.splitlines():
        stripped = text.strip()
        if stripped.startswith("[") and not stripped.startswith("[["):
            if table == "hold":
                out += rest_of_hold()
            table = stripped[1:].split("]")[0].strip()
        key = stripped.split("=")[0].strip()
        if table == "hold" and key in lines:
            out.append(lines[key])
            written.add(key)
            continue
        out.append(text)
    if table == "hold":
        out += rest_of_hold()
    elif len(written) < len(lines):
        out += ["", "[hold]", *rest_of_hold()]
    comments = [f"# {h}" if h else "#" for h in header.splitlines()]
    return "\n".join(comments + out) + "\n"


@dataclass
class HoldRequest:
    """Everything an identification of ``[hold]`` values was asked.

    Attributes:
        guide_path: the guide config the identified values go into (its other values are
            copied, comments included).
        out: the run folder for report.txt and report.json (created after a successful fit).
        output: the guide config to write (atomically); default ``out/guide.toml``.
        period: the control period [s]; None: the guide config's rate.
    """

    robot: str
    wrench: str
    tool: ToolConfig
    guide_path: Path
    out: Path
    output: Path | None = None
    robot_options: dict[str, Any] = field(default_factory=dict)
    wrench_options: dict[str, Any] = field(default_factory=dict)
    seed: int = 0
    period: float | None = None

    @property
    def bench(self) -> Bench:
        return Bench(self.robot, self.wrench, self.tool, self.robot_options,
                     self.wrench_options, self.seed, self.period)  # fmt: skip


@dataclass(frozen=True)
class Identified:
    """What an identification hands to the guide config it writes.

    Attributes:
        what: what was identified, by which command (the header's first line).
        table: the report (report.txt, and the header's comments).
        lines: the ``[hold]`` lines (:func:`hold_line`).
        report: report.json's own fields.
        where: how the robot stood, appended to the header's second line (", tool clamped at
            q = ...").
    """

    what: str
    table: str
    lines: dict[str, str]
    report: dict[str, Any]
    where: str = ""


def write_identified(req: HoldRequest, command: str,
                     identify: Callable[[GuideConfig], Identified]) -> str:  # fmt: skip
    """Run ``identify`` on the request's guide config with the run folder locked for
    ``command``, and write the guide config with its values, report.txt and report.json;
    returns the report. Nothing is written unless ``identify`` returned.

    Raises:
        ConfigError: the guide config is invalid, or would be with the identified values.
        whatever ``identify`` raises (nothing written).
    """
    from hgcli.config import load, validate
    from hgcli.runlock import RunLock

    guide = load(GuideConfig, req.guide_path)
    made = not req.out.exists()
    try:
        with RunLock(req.out, command):
            done = identify(guide)
            stamp = _dt.datetime.now(_dt.UTC).replace(microsecond=0).isoformat()
            header = (f"{req.guide_path.name} with {done.what}\non {stamp}, robot "
                      f"{req.robot}{done.where}:\n{done.table}")  # fmt: skip
            text = with_hold_values(req.guide_path.read_text(encoding="utf-8"), done.lines,
                                    header)  # fmt: skip
            validate(GuideConfig, tomllib.loads(text), "the identified guide config")
            output = req.output or req.out / "guide.toml"
            req.out.mkdir(parents=True, exist_ok=True)
            (req.out / "report.txt").write_text(done.table + "\n", encoding="utf-8")
            report = {"created": stamp, "robot": req.robot, "guide_config": str(req.guide_path),
                      **done.report}  # fmt: skip
            (req.out / "report.json").write_text(json.dumps(report, indent=2) + "\n",
                                                 encoding="utf-8")  # fmt: skip
            _write_atomically(output, text)
    finally:
        if made:
            with contextlib.suppress(OSError):
                req.out.rmdir()  # only when empty: a refused identification leaves no folder
    return f"{done.table}\nwrote {output} (hg guide --config {output})"


def _write_atomically(path: Path, text: str) -> None:
    path.parent.mkdir(parents=True, exist_ok=True)
    fd, tmp = tempfile.mkstemp(prefix=f".{path.name}.", suffix=".tmp", dir=path.parent)
    try:
        with os.fdopen(fd, "w", encoding="utf-8") as f:
            f.write(text)
        os.replace(tmp, path)
    except BaseException:
        Path(tmp).unlink(missing_ok=True)
        raise
