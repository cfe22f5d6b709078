"""Entry point of `hg`: the Typer app, global options and the one-line error handling."""

from __future__ import annotations

import logging
import sys
import traceback

import typer

from hgcli import interrupts
from hgcli.cli import guide as guide_cmd
from hgcli.cli import plugins as plugins_cmd

app = typer.Typer(
    name="hg",
    help="Precise hand-guiding for collaborative robots: calibrate the tool, guide, evaluate.",
    no_args_is_help=True,
    add_completion=True,  # --install-completion, --show-completion (docs: README)
    pretty_exceptions_enable=False,
    # help text is plain text: rich markup would eat the units ("[s]" is its strike-through)
    rich_markup_mode=None,
    context_settings={"help_option_names": ["-h", "--help"]},
)

_state = {"debug": False}


def _version(value: bool) -> None:
    if value:
        from hgcli import __version__

        typer.echo(f"hg {__version__}")
        raise typer.Exit()


@app.callback()
def _global(
    debug: bool = typer.Option(False, "--debug", help="Show tracebacks and debug logging."),
    version: bool = typer.Option(
        False, "--version", callback=_version, is_eager=True, help="Print the version and exit."
    ),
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

    for name in ("calibrate", "evaluate", "doctor"):
        try:
            mod = importlib.import_module(f"hgcli.cli.{name}")
        except ModuleNotFoundError as err:
            if err.name != f"hgcli.cli.{name}":
                raise
            continue
        mod.register(app)


CORE_COMMANDS = ("guide", "plugins", "calibrate", "evaluate", "doctor")


def _register_plugin_commands() -> None:
    """Mount the subcommands plugins register under ``hgcli.commands``.

    A plugin command that cannot be loaded, or that claims a core command's name or another
    plugin's, is left out with one warning line on stderr: one broken plugin never breaks `hg`.
    """
    from hgcli import registry
    from hgcli.errors import HgError

    for name, info in sorted(registry.available("command").items()):
        if name in CORE_COMMANDS:
            print(
                f"hg: warning: command plugin {name!r} ({info.distribution}) clashes with a "
                "core command; left out",
                file=sys.stderr,
            )
            continue
        try:
            target = registry.load_object("command", name)
        except HgError as err:
            print(f"hg: warning: {err}; command left out", file=sys.stderr)
            continue
        if isinstance(target, typer.Typer):
            app.add_typer(target, name=name)
        elif callable(target):
            app.command(name=name)(target)
        else:
            print(
                f"hg: warning: command plugin {name!r} ({info.target}) is neither a typer.Typer "
                "nor a function; left out",
                file=sys.stderr,
            )


_register_optional()
_register_plugin_commands()


def main(argv: list[str] | None = None) -> int:
    """Run `hg`; an HgError becomes one line on stderr and exit code 2 (--debug: traceback)."""
    from typer._click import exceptions as click_errors

    from hgcli.errors import HgError

    try:
        # not standalone: the parser's own errors come here, to be one line like the rest
        code = app(args=argv, prog_name="hg", standalone_mode=False)
        interrupts.checkpoint()  # a Ctrl-C held during an import the command made
        if code == 130:  # a command interrupted (Typer makes KeyboardInterrupt exit 130)
            print(f"hg: {interrupts.last_reason() or 'interrupted'}", file=sys.stderr)
    except SystemExit as err:
        return err.code if isinstance(err.code, int) else (0 if err.code is None else 1)
    except click_errors.NoArgsIsHelpError as err:  # `hg`, `hg evaluate`: the help
        print(err.ctx.get_help() if err.ctx is not None else err.format_message())
        return 2
    except click_errors.UsageError as err:
        where = err.ctx.command_path if err.ctx is not None else "hg"
        print(f"{where}: error: {err.format_message()} (see {where} -h)", file=sys.stderr)
        return 2
    except click_errors.ClickException as err:
        print(f"hg: error: {err.format_message()}", file=sys.stderr)
        return err.exit_code
    except typer.Abort:
        print("hg: interrupted", file=sys.stderr)
        return 130
    except HgError as err:
        if _state["debug"]:
            traceback.print_exc()
        print(f"hg: error: {err}", file=sys.stderr)
        return 2
    except KeyboardInterrupt as err:
        print(f"hg: {'terminated (SIGTERM)' if 'SIGTERM' in str(err) else 'interrupted'}",
              file=sys.stderr)
        return 130
    return code if isinstance(code, int) else 0


if __name__ == "__main__":
    interrupts.install()
    sys.exit(main())
