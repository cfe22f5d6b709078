"""Options and helpers shared by the subcommands."""

from __future__ import annotations

import datetime as _dt
from pathlib import Path

import typer

from hgcli.config import configs_dir

ROBOT = typer.Option("sim", "--robot", help="Robot driver plugin (hg plugins lists them).")
WRENCH = typer.Option("ft", "--wrench", help="Wrench source plugin: ft, joint-torque, ...")
TOOL = typer.Option(
    "default", "--tool", help="Tool config: a name under configs/tools/ or a .toml file."
)
ROBOT_CONFIG = typer.Option(None, "--robot-config", help="TOML file of robot plugin options.")
WRENCH_CONFIG = typer.Option(None, "--wrench-config", help="TOML file of wrench plugin options.")
NETFT_HOST = typer.Option(
    None,
    "--netft-host",
    help="Address of the Net F/T sensor (--wrench netft); a loopback address on the simulator "
    "serves a simulated sensor fed by its flange sensor (docs/netft.md).",
)
FRI_HOST = typer.Option(
    None, "--fri-host",
    help="Address of the KUKA controller (--robot iiwa): the FRI datagrams are accepted from "
         "it only (docs/fri.md).")
OUT = typer.Option(None, "--out", "-o", help="Run folder; default runs/<date-time>-<command>.")
SEED = typer.Option(0, "--seed", help="Seed of simulated noise and operator.")


def wrench_options(wrench_config: Path | None, netft_host: str | None) -> dict:
    """The wrench plugin's options: the --wrench-config file, then --netft-host over it."""
    from hgcli.session import options_from

    options = options_from(wrench_config)
    if netft_host is not None:
        options["host"] = netft_host
    return options


def run_dir(out: Path | None, command: str) -> Path:
    if out is None:
        stamp = _dt.datetime.now().strftime("%Y%m%d-%H%M%S")
        out = Path("runs") / f"{stamp}-{command}"
        k = 1
        while out.exists():
            out = Path("runs") / f"{stamp}-{command}-{k}"
            k += 1
    out.mkdir(parents=True, exist_ok=True)
    return out


def default_scenario(robot: str, operator: str | None) -> Path | None:
    """The operator scenario: given, or the paper's on the simulator; 'none' for no operator."""
    from hgcli.config import resolve

    if operator is None:
        return resolve("scenarios", "paper") if robot == "sim" else None
    if operator.lower() == "none":
        return None
    return resolve("scenarios", operator)


def default_guide_config(wrench: str) -> Path:
    specific = configs_dir() / f"guide-{wrench}.toml"
    return specific if specific.exists() else configs_dir() / "guide.toml"
