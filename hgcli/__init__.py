"""hgcli: precise end-effector hand-guiding for collaborative robots.

Plugins import :mod:`hgcli.api`; the names re-exported here are the most used of it. The method
is Safeea, Bearee and Neto, "End-effector precise hand-guiding for collaborative robots";
equation numbers in docstrings are the paper's.
"""

from typing import TYPE_CHECKING

if TYPE_CHECKING:  # for type checkers; at run time they come from __getattr__ below
    from hgcli.api import (
        ConfigError,
        DriverError,
        HgError,
        KinematicsSnapshot,
        NonFiniteSampleError,
        PluginContext,
        RobotDriver,
        RobotState,
        SessionEndedError,
        Strict,
        ToolConfig,
        Twist,
        Wrench,
        WrenchSample,
        WrenchSource,
        WrenchSourceError,
    )

__all__ = [
    "ConfigError",
    "DriverError",
    "HgError",
    "KinematicsSnapshot",
    "NonFiniteSampleError",
    "PluginContext",
    "RobotDriver",
    "RobotState",
    "SessionEndedError",
    "Strict",
    "ToolConfig",
    "Twist",
    "Wrench",
    "WrenchSample",
    "WrenchSource",
    "WrenchSourceError",
    "__version__",
]

_API = frozenset(__all__) - {"__version__"}


def __getattr__(name: str) -> object:
    """The re-exported names of :mod:`hgcli.api`, imported when first used: ``import hgcli``
    stays light, so that the `hg` command line takes Ctrl-C before the heavy imports
    (:mod:`hgcli.interrupts`)."""
    if name in _API:
        from hgcli import api

        return getattr(api, name)
    if name == "__version__":  # one source: the version in pyproject.toml, as installed
        from importlib import metadata

        try:
            return metadata.version("hgcli")
        except metadata.PackageNotFoundError:  # a checkout on sys.path never installed
            return "0+unknown"
    raise AttributeError(f"module 'hgcli' has no attribute {name!r}")
