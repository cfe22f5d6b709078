"""Helpers for the FRI tests: the `iiwa` driver and the simulated controller on loopback.

Both sides bind ephemeral ports on 127.0.0.1: the controller first, then the driver (told the
controller's port), then the controller is told the driver's port before it starts sending.
"""

from __future__ import annotations

import contextlib
import socket
import sys
from collections.abc import Iterator
from typing import Any

import numpy as np
from hg_fri_sim.controller_sim import ControllerSim, ControllerSimConfig
from hg_fri_sim.sim_backend import RobotBackend
from hg_iiwa.driver import IiwaDriver

from hgcli.api import PluginContext, ToolConfig

TOOL = ToolConfig(mass=1.0, com=[0.0, 0.0, 0.05])

#: Quick start, a session that stays open, and a quality policy that tolerates a loaded test
#: machine (two busy cores) while still ending the overlay when the client stops answering:
#: an answer is late only 50 ms after its message, not one command period after it.
SIM_DEFAULTS: dict[str, Any] = {
    "host": "127.0.0.1", "port": 0, "send_period_ms": 5, "overlay_start_s": 0.02,
    "close_after_s": None,
    "quality": {"window": 100, "good": 0.5, "fair": 0.3, "max_consecutive_misses": 40,
                "late_ms": 50.0},
}
#: The same policy, but an answer later than one command period is late (the default).
ONE_PERIOD_QUALITY: dict[str, Any] = {**SIM_DEFAULTS["quality"], "late_ms": None}
DRIVER_DEFAULTS: dict[str, Any] = {
    "client_host": "127.0.0.1", "client_port": 0, "connect_timeout_s": 5.0,
    "start_timeout_s": 10.0, "receive_timeout_s": 0.5,
}


def sim_config(**over: Any) -> ControllerSimConfig:
    return ControllerSimConfig.model_validate({**SIM_DEFAULTS, **over})


def context(period_s: float) -> PluginContext:
    return PluginContext(tool=TOOL, period=period_s)


@contextlib.contextmanager
def link(sim: dict[str, Any] | None = None, driver: dict[str, Any] | None = None,
         period_s: float | None = None, backend: RobotBackend | None = None,
         opened: bool = True) -> Iterator[tuple[IiwaDriver, ControllerSim]]:
    """A driver (open, or only bound) and a running controller that sends to it."""
    cfg = sim_config(**(sim or {}))
    controller = ControllerSim(cfg, backend)
    _, port = controller.open()
    if period_s is None:
        period_s = cfg.send_period_ms * 1e-3 * max(1, cfg.receive_multiplier)
    drv = IiwaDriver.from_options({**DRIVER_DEFAULTS, "controller_port": port, **(driver or {})},
                                  context(period_s))
    host, client_port = drv.bind()
    controller.set_client("127.0.0.1", client_port)
    controller.start()
    try:
        if opened:
            drv.open()
        yield drv, controller
    finally:
        drv.close()
        controller.stop()


def hold_loop(drv: IiwaDriver, ticks: int, wiggle: float = 0.0) -> list[Any]:
    """Read and command ``ticks`` times: the ipo position plus a small sine on A1 [rad]."""
    states = []
    for i in range(ticks):
        s = drv.read()
        q = s.q_commanded.copy()
        q[0] += wiggle * np.sin(i / 10.0)
        drv.command(q)
        states.append(s)
    return states


def free_udp_port() -> int:
    """A port that was free a moment ago (for drivers built inside run_guide)."""
    with socket.socket(socket.AF_INET, socket.SOCK_DGRAM) as s:
        s.bind(("127.0.0.1", 0))
        return s.getsockname()[1]


@contextlib.contextmanager
def switch_interval(seconds: float) -> Iterator[None]:
    """Let other threads take the interpreter every ``seconds`` [s] inside the block.

    The `iiwa` driver's keep-alive thread answers only when it gets the interpreter; a caller
    that computes in Python while the driver holds decides whether to shorten the interval
    (the default 5 ms is a whole send period at 200 Hz)."""
    before = sys.getswitchinterval()
    sys.setswitchinterval(seconds)
    try:
        yield
    finally:
        sys.setswitchinterval(before)
