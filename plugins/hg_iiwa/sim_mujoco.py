"""The simulated controller's robot in MuJoCo: the `sim` robot with its simulated operator.

Only ``hg fri-sim`` imports this module (it imports MuJoCo through ``hg_sim.robot``); the `iiwa`
driver never does. The physics advances only while the overlay commands (COMMANDING_ACTIVE),
so the operator's scenario starts with the overlay, as in the direct simulation run; before
and after, the robot stands in its position hold and its torques are re-measured with noise.
"""

from __future__ import annotations

from pathlib import Path
from typing import Any

import numpy as np
from hg_sim.robot import SimRobot

from hgcli.config import ToolConfig
from hgcli.plugin_api import PluginContext

from .messages import Array
from .sim_backend import BackendState

__all__ = ["MujocoBackend"]


class MujocoBackend:
    """:class:`hg_sim.robot.SimRobot` behind the controller.

    Args:
        tool: the tool on the flange (the physics' tool).
        scenario: the simulated operator's scenario file, or None (hands off).
        seed: seed of the operator and the sensor noise.
        options: the `sim` robot's options (``hg_sim.robot.SimConfig``).
    """

    def __init__(self, tool: ToolConfig, scenario: Path | None = None, seed: int = 0,
                 options: dict[str, Any] | None = None) -> None:
        self.tool = tool
        self.scenario = scenario
        self.seed = seed
        self.options = dict(options or {})
        self.robot: SimRobot | None = None

    def start(self, period_s: float) -> BackendState:
        context = PluginContext(tool=self.tool, period=period_s, seed=self.seed,
                                scenario=self.scenario)
        self.robot = SimRobot.from_options(self.options, context)
        self.robot.open()
        return self._state()

    def step(self, q_target: Array | None) -> BackendState:
        assert self.robot is not None
        if q_target is not None:
            self.robot.command(q_target)
        return self._state()

    @property
    def finished(self) -> bool:
        return self.robot is not None and self.robot.finished is not None

    def close(self) -> None:
        if self.robot is not None:
            self.robot.close()
            self.robot = None

    def _state(self) -> BackendState:
        assert self.robot is not None
        s = self.robot.read()
        q_cmd = s.q_commanded if s.q_commanded is not None else s.q
        return BackendState(s.q, s.tau_measured, s.tau_external, np.asarray(q_cmd, dtype=float))
