"""Plugin discovery through entry points: lazy and by name.

Three entry-point groups:

- ``hgcli.robots``: robot drivers, ``name = "module:Class"`` (a :class:`~hgcli.api.RobotDriver`);
- ``hgcli.wrench_sources``: wrench sources (a :class:`~hgcli.api.WrenchSource`);
- ``hgcli.commands``: subcommands of ``hg``, ``name = "module:object"`` where the object is a
  ``typer.Typer`` (mounted as ``hg NAME ...``) or a function (``hg NAME``, its parameters the
  options).

Listing reads only entry-point metadata; :func:`load` imports exactly the one plugin selected,
so choosing the ``iiwa`` robot never imports MuJoCo. Two distributions that register one name
make that name an error naming both, never a silent pick.
"""

from __future__ import annotations

from dataclasses import dataclass
from importlib import metadata
from typing import TYPE_CHECKING, Any

from hgcli import interrupts
from hgcli.errors import PluginConflictError, PluginLoadError, UnknownPluginError

if TYPE_CHECKING:
    from hgcli.plugin_api import RobotDriver, WrenchSource

GROUPS = {"robot": "hgcli.robots", "wrench": "hgcli.wrench_sources", "command": "hgcli.commands"}


@dataclass(frozen=True)
class PluginInfo:
    kind: str
    name: str
    target: str  # "module:Class"
    distribution: str
    version: str = "?"


def entries(kind: str) -> list[PluginInfo]:
    """Every registration of ``kind`` ("robot", "wrench" or "command"), duplicates included."""
    seen: set[tuple[str, str, str]] = set()
    found = []
    for ep in metadata.entry_points(group=GROUPS[kind]):
        dist = ep.dist.name if ep.dist is not None else "?"
        version = ep.dist.version if ep.dist is not None else "?"
        key = (ep.name, ep.value, dist)
        if key in seen:  # one distribution seen twice on sys.path
            continue
        seen.add(key)
        found.append(PluginInfo(kind, ep.name, ep.value, dist, version))
    return found


def available(kind: str) -> dict[str, PluginInfo]:
    """The installed plugins of ``kind`` by name (the first registration of a duplicate)."""
    found: dict[str, PluginInfo] = {}
    for info in entries(kind):
        found.setdefault(info.name, info)
    return found


def conflicts(kind: str) -> dict[str, list[PluginInfo]]:
    """Names registered by more than one distribution (or twice), with every registration."""
    by_name: dict[str, list[PluginInfo]] = {}
    for info in entries(kind):
        by_name.setdefault(info.name, []).append(info)
    return {name: infos for name, infos in by_name.items() if len(infos) > 1}


def load_object(kind: str, name: str) -> Any:
    """Import and return the object registered as ``name`` in ``kind``'s group."""
    registrations = [i for i in entries(kind) if i.name == name]
    if not registrations:
        raise UnknownPluginError(kind, name, available(kind))
    if len(registrations) > 1:
        raise PluginConflictError(kind, name, [(i.distribution, i.target) for i in registrations])
    (info,) = registrations
    (ep,) = [
        e
        for e in metadata.entry_points(group=GROUPS[kind])
        if e.name == name and e.value == info.target
    ][:1]
    try:
        loaded = ep.load()
    except Exception as err:
        interrupts.checkpoint()  # a Ctrl-C held during the import is what failed it
        raise PluginLoadError(
            f"{kind} plugin {name!r} ({info.target}, {info.distribution}) failed to import: "
            f"{type(err).__name__}: {err}"
        ) from err
    interrupts.checkpoint()
    return loaded


def load(kind: str, name: str) -> type[RobotDriver] | type[WrenchSource]:
    """Import and return the robot driver or wrench source class registered as ``name``."""
    from hgcli.plugin_api import RobotDriver, WrenchSource

    cls = load_object(kind, name)
    base = RobotDriver if kind == "robot" else WrenchSource
    if not (isinstance(cls, type) and issubclass(cls, base)):
        target = available(kind)[name].target
        raise PluginLoadError(f"{kind} plugin {name!r} ({target}) is not a {base.__name__}")
    cls.name = name
    return cls
