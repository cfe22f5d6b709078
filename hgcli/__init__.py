"""hgcli: precise end-effector hand-guiding for collaborative robots.

The public API that plugins import. The method is Safeea, Bearee and Neto, "End-effector precise
hand-guiding for collaborative robots"; equation numbers in docstrings are the paper's.
"""

from hgcli.config import Strict, ToolConfig
from hgcli.core.snapshot import KinematicsSnapshot
from hgcli.core.spatial import Twist, Wrench
from hgcli.errors import (
    ConfigError,
    DriverError,
    HgError,
    NonFiniteSampleError,
    SessionEndedError,
    WrenchSourceError,
)
from hgcli.plugin_api import PluginContext, RobotDriver, RobotState, WrenchSample, WrenchSource

__version__ = "0.1.0"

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
