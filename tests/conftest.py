"""Shared fixtures."""

from __future__ import annotations

import os
import signal
from collections.abc import Iterator
from pathlib import Path

import numpy as np
import pytest
from hypothesis import HealthCheck, settings

from hgcli import session
from hgcli.config import GuideConfig, ToolConfig

# "ci" (the default): the same examples on every run and machine, so that a run's outcome is
# the code's, not the draw's; HYPOTHESIS_PROFILE=explore draws new ones each run.
settings.register_profile(
    "ci", deadline=None, suppress_health_check=[HealthCheck.too_slow], derandomize=True
)
settings.register_profile(
    "explore", deadline=None, suppress_health_check=[HealthCheck.too_slow]
)
settings.load_profile(os.environ.get("HYPOTHESIS_PROFILE", "ci"))

ROOT = Path(__file__).resolve().parent.parent
HOME = np.deg2rad([0.0, 30.0, 0.0, -90.0, 0.0, 60.0, 0.0])


@pytest.fixture(scope="session", autouse=True)
def ctrl_c_raises() -> Iterator[None]:
    """Ctrl-C raises KeyboardInterrupt, as in a terminal, also where the suite was started with
    SIGINT ignored (a background job of a non-interactive shell, ``nohup``: Python then leaves
    it ignored, and the tests that raise SIGINT would see nothing). Children the tests start get
    the default disposition, as from a terminal."""
    previous = signal.getsignal(signal.SIGINT)
    if previous is signal.SIG_IGN:
        signal.signal(signal.SIGINT, signal.default_int_handler)
    yield
    if previous is signal.SIG_IGN:
        signal.signal(signal.SIGINT, previous)


@pytest.fixture(scope="session")
def tool() -> ToolConfig:
    return session.load_tool("default")


@pytest.fixture(scope="session")
def guide_config() -> GuideConfig:
    return session.load_guide_config(ROOT / "configs" / "guide.toml")


@pytest.fixture(scope="session")
def kinematics(tool):
    return session.make_kinematics(tool)
