"""`hg plugins`: list the installed robot drivers and wrench sources (nothing is imported)."""

from __future__ import annotations

import typer


def plugins() -> None:
    """List installed plugins: robot drivers (--robot) and wrench sources (--wrench)."""
    from hgcli import registry

    for kind, title in (
        ("robot", "robot drivers (--robot)"),
        ("wrench", "wrench sources (--wrench)"),
    ):
        typer.echo(f"{title}:")
        for info in sorted(registry.available(kind).values(), key=lambda i: i.name):
            typer.echo(f"  {info.name:<14} {info.target:<45} [{info.distribution}]")
