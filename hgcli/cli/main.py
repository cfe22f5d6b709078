"""Entry point of `hg`: the Typer app, global options and the one-line error handling."""

from __future__ import annotations

import logging
import sys
import traceback

import typer

from hgcli.cli import guide as guide_cmd
from hgcli.cli import plugins as plugins_cmd

app = typer.Typer(
    name="hg",
    help="Precise hand-guiding for collaborative robots: calibrate the tool, guide, evaluate.",
    no_args_is_help=True,
    add_completion=False,
    pretty_exceptions_enable=False,
)

_state = {"debug": False}


@app.callback()
def _global(
    debug: bool = typer.Option(False, "--debug", help="Show tracebacks and debug logging."),
) -> None:
    _state["debug"] = debug
    logging.basicConfig(
        level=logging.DEBUG if debug else logging.WARNING,
        format="%(levelname)s %(name)s: %(message)s",
    )


app.command(name="guide")(guide_cmd.guide)
app.command(name="plugins")(plugins_cmd.plugins)


def _register_optional() -> None:
    """Subcommands whose modules may not exist in every build."""
    import importlib

    for name in ("calibrate", "evaluate", "netft_sim", "fri_sim"):
        try:
            mod = importlib.import_module(f"hgcli.cli.{name}")
        except ModuleNotFoundError as err:
            if err.name != f"hgcli.cli.{name}":
                raise
            continue
        mod.register(app)


_register_optional()


def main(argv: list[str] | None = None) -> int:
    """Run `hg`; an HgError becomes one line on stderr and exit code 2 (--debug: traceback)."""
    from hgcli.errors import HgError

    try:
        app(args=argv, prog_name="hg")
    except SystemExit as err:
        return err.code if isinstance(err.code, int) else (0 if err.code is None else 1)
    except HgError as err:
        if _state["debug"]:
            traceback.print_exc()
        print(f"hg: error: {err}", file=sys.stderr)
        return 2
    except KeyboardInterrupt:
        print("hg: interrupted", file=sys.stderr)
        return 130
    return 0


if __name__ == "__main__":
    sys.exit(main())
