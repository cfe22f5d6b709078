"""Mock plugins beside the interfaces: a perfect robot and a scripted wrench source.

They carry no physics and no sockets, so the loop, the CLI and every contract can be tested
without MuJoCo or a network; the contract tests (``tests/test_plugin_contract.py``) run the same
checks against these and against every real plugin.
"""

from __future__ import annotations

from collections.abc import Callable
from typing import Any

import numpy as np
from pydantic import Field

from hgcli.config import Strict
from hgcli.core.snapshot import KinematicsSnapshot
from hgcli.core.spatial import Wrench
from hgcli.errors import DriverError
from hgcli.plugin_api import PluginContext, RobotDriver, RobotState, WrenchSample, WrenchSource

HOME_DEG = [0.0, 30.0, 0.0, -90.0, 0.0, 60.0, 0.0]


class MockRobotConfig(Strict):
    start_q_deg: list[float] = Field(
        default_factory=lambda: list(HOME_DEG), min_length=7, max_length=7
    )
    fail_after: int | None = Field(None, description="raise DriverError after this many reads")


class MockRobot(RobotDriver):
    """A robot that is exactly where it was commanded, one period later."""

    Config = MockRobotConfig
    name = "mock"

    def __init__(self, config: MockRobotConfig, context: PluginContext) -> None:  # type: ignore[override]
        super().__init__(config, context)
        self.cfg = config
        self.commands: list[np.ndarray] = []
        self.holds: list[np.ndarray] = []

    def _open(self) -> None:
        self._q = np.deg2rad(self.cfg.start_q_deg)
        self._t = 0.0
        self._reads = 0
        self._state = self._make()

    def _make(self) -> RobotState:
        zeros = np.zeros(7)
        return RobotState(self._t, self._q.copy(), zeros, zeros, (), self._q.copy())

    def read(self) -> RobotState:
        if not self.is_open:
            raise DriverError("mock robot is not open")
        self._reads += 1
        if self.cfg.fail_after is not None and self._reads > self.cfg.fail_after:
            raise DriverError("mock connection lost")
        if self._reads > 1:
            self._t += self.context.period
        self._state = self._make()
        return self._state

    def command(self, q: np.ndarray) -> None:
        q = np.asarray(q, dtype=float)
        if q.shape != (7,) or not np.all(np.isfinite(q)):
            raise DriverError(f"joint command must be 7 finite values, got {q.tolist()}")
        self.commands.append(q.copy())
        self._q = q.copy()

    def hold(self, q: np.ndarray) -> None:
        self.holds.append(np.asarray(q, dtype=float).copy())
        self.command(q)

    def last_state(self) -> RobotState:
        return self._state


class ScriptedWrenchConfig(Strict):
    wrench: list[float] = Field(default_factory=lambda: [0.0] * 6, min_length=6, max_length=6)


class ScriptedWrenchSource(WrenchSource):
    """Returns ``script(state, kin)`` if given, else a constant wrench from its config."""

    Config = ScriptedWrenchConfig
    name = "scripted"

    def __init__(
        self,
        config: ScriptedWrenchConfig,
        context: PluginContext,  # type: ignore[override]
        script: Callable[[RobotState, KinematicsSnapshot], Any] | None = None,
    ) -> None:
        super().__init__(config, context)
        self.script = script

    def read(self, state: RobotState, kin: KinematicsSnapshot) -> WrenchSample:
        if self.script is not None:
            w = self.script(state, kin)
        else:
            w = np.asarray(self.config.wrench, dtype=np.float64)  # type: ignore[attr-defined]
        if isinstance(w, Exception):
            raise w
        return WrenchSample(Wrench.from_array(np.asarray(w, dtype=np.float64)), state.time)
