"""Options and helpers shared by the subcommands."""

from __future__ import annotations

import datetime as _dt
import os
from pathlib import Path

import typer

from hgcli.errors import ConfigError

ROBOT = typer.Option("sim", "--robot", help="Robot driver plugin (hg plugins lists them).")
WRENCH = typer.Option("ft", "--wrench", help="Wrench source plugin: ft, joint-torque, ...")
TOOL = typer.Option(
    "default", "--tool", help="Tool config: a name under configs/tools/ or a .toml file."
)
ROBOT_CONFIG = typer.Option(None, "--robot-config", help="TOML file of robot plugin options.")
WRENCH_CONFIG = typer.Option(None, "--wrench-config", help="TOML file of wrench plugin options.")
ROBOT_OPTION = typer.Option(
    None,
    "--robot-option",
    "-R",
    metavar="KEY=VALUE",
    help="One option of the robot plugin, over --robot-config; repeatable. VALUE is read as "
    "TOML (1e4, true, [0, 30], \"text\") or else as plain text; KEY may be dotted "
    "(faults.loss=0.1). Example: --robot-option model=ur5e.",
)
WRENCH_OPTION = typer.Option(
    None,
    "--wrench-option",
    "-W",
    metavar="KEY=VALUE",
    help="One option of the wrench plugin, over --wrench-config; repeatable, as "
    "--robot-option. Example: --wrench-option host=192.168.1.1.",
)
OUT = typer.Option(None, "--out", "-o", help="Run folder; default runs/<date-time>-<command>.")
SEED = typer.Option(0, "--seed", help="Seed of simulated noise and operator.")


def plugin_options(config_file: Path | None, pairs: list[str] | None, flag: str) -> dict:
    """A plugin's options: the TOML file, then each ``KEY=VALUE`` of ``flag`` over it.

    The plugin's own options model validates the result when the plugin is constructed.

    Raises:
        ConfigError: a pair without ``=`` or with an empty key, named with its flag.
    """
    from hgcli.session import options_from

    options = options_from(config_file)
    for pair in pairs or []:
        key, sep, text = pair.partition("=")
        key = key.strip()
        if not sep or not key or any(not part for part in key.split(".")):
            raise ConfigError(flag, [f"{pair!r}: expected KEY=VALUE"])
        target = options
        *parents, leaf = key.split(".")
        for part in parents:
            child = target.setdefault(part, {})
            if not isinstance(child, dict):
                raise ConfigError(flag, [f"{pair!r}: {part} is not a table"])
            target = child
        target[leaf] = parse_value(text)
    return options


def parse_value(text: str) -> object:
    """A command-line value: TOML if it parses as a TOML value, else the text itself."""
    import tomllib

    try:
        return tomllib.loads(f"v = {text}")["v"]
    except tomllib.TOMLDecodeError:
        return text


def run_dir(out: Path | None, command: str) -> Path:
    """The run folder, created: ``out``, or a new ``runs/<date-time>-<command>``.

    Raises:
        ConfigError: ``out`` is a file, or the folder cannot be created (read-only, no
            permission), named with ``--out``.
    """
    if out is None:
        stamp = _dt.datetime.now().strftime("%Y%m%d-%H%M%S")
        out = Path("runs") / f"{stamp}-{command}"
        k = 1
        while out.exists():
            out = Path("runs") / f"{stamp}-{command}-{k}"
            k += 1
    if out.exists() and not out.is_dir():
        raise ConfigError(f"--out {out}", ["exists and is not a folder"])
    try:
        out.mkdir(parents=True, exist_ok=True)
    except OSError as err:
        problem = f"cannot create the run folder: {err.strerror}"
        raise ConfigError(f"--out {out}", [problem]) from err
    if not os.access(out, os.W_OK | os.X_OK):
        raise ConfigError(f"--out {out}", ["the run folder is not writable"])
    return out


def remove_if_empty(run: Path) -> None:
    """Remove the run folder ``run`` if nothing was written to it."""
    try:
        run.rmdir()
    except OSError:
        pass


def default_scenario(robot: str, operator: str | None) -> Path | None:
    """The operator scenario: given, or the paper's on the simulator; 'none' for no operator.

    A name is looked up as ``scenarios/<name>.toml`` along ``HG_CONFIG_PATH``, then
    ``./configs``, then the configs shipped with hgcli (:func:`hgcli.config.resolve`).
    """
    from hgcli.config import resolve  # pydantic and numpy: not imported for hg --help

    if operator is None:
        return resolve("scenarios", "paper") if robot == "sim" else None
    if operator.lower() == "none":
        return None
    return resolve("scenarios", operator)


def default_guide_config(wrench: str) -> Path:
    """The guide config when ``--config`` is not given: ``guide-<wrench>.toml``, else
    ``guide.toml``.

    Each name is looked up along ``HG_CONFIG_PATH``, then ``./configs``, then the configs
    shipped with hgcli (:func:`hgcli.config.config_search_path`). The wrench source's own file
    wins over a ``guide.toml`` in an earlier folder: its dead-bands are tuned to that source.
    """
    from hgcli.config import guide_config_path

    return guide_config_path(wrench)


def robot_rate(robot: str, options: dict) -> float | None:
    """The control rate [Hz] the robot plugin ``robot`` sets (``RobotDriver.probe_period``,
    e.g. a controller's send period), or None when it sets none: the config's rate applies.

    Raises:
        ConfigError: the options are not the plugin's; DriverError: the robot did not answer.
    """
    from hgcli import registry
    from hgcli.config import validate

    cls = registry.load("robot", robot)
    period = cls.probe_period(validate(cls.Config, options, f"{cls.name} options",
                                       show_input=True))
    return None if period is None else 1.0 / period
