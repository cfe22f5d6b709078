"""Plugin discovery through entry points: lazy and by name.

Listing the plugins reads only entry-point metadata; :func:`load` imports exactly the one
selected, so choosing the ``iiwa`` robot never imports MuJoCo.
"""

from __future__ import annotations

from dataclasses import dataclass
from importlib import metadata
from typing import TYPE_CHECKING

from hgcli.errors import PluginLoadError, UnknownPluginError

if TYPE_CHECKING:
    from hgcli.plugin_api import RobotDriver, WrenchSource

GROUPS = {"robot": "hgcli.robots", "wrench": "hgcli.wrench_sources"}


@dataclass(frozen=True)
class PluginInfo:
    kind: str
    name: str
    target: str  # "module:Class"
    distribution: str


def available(kind: str) -> dict[str, PluginInfo]:
    """The installed plugins of ``kind`` ("robot" or "wrench"), by name."""
    found: dict[str, PluginInfo] = {}
    for ep in metadata.entry_points(group=GROUPS[kind]):
        dist = ep.dist.name if ep.dist is not None else "?"
        found[ep.name] = PluginInfo(kind, ep.name, ep.value, dist)
    return found


def load(kind: str, name: str) -> type[RobotDriver] | type[WrenchSource]:
    """Import and return the plugin class registered as ``name``."""
    from hgcli.plugin_api import RobotDriver, WrenchSource

    plugins = available(kind)
    if name not in plugins:
        raise UnknownPluginError(kind, name, plugins)
    (ep,) = [e for e in metadata.entry_points(group=GROUPS[kind]) if e.name == name]
    try:
        cls = ep.load()
    except Exception as err:
        raise PluginLoadError(
            f"{kind} plugin {name!r} ({ep.value}) failed to import: {err}"
        ) from err
    base = RobotDriver if kind == "robot" else WrenchSource
    if not (isinstance(cls, type) and issubclass(cls, base)):
        raise PluginLoadError(f"{kind} plugin {name!r} ({ep.value}) is not a {base.__name__}")
    cls.name = name
    return cls
