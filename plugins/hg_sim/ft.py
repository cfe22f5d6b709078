"""The `ft` wrench source: the robot's own flange F/T sensor.

On the simulation this is MuJoCo's force and torque sensor on the flange, with configurable
white noise, a constant bias and a sample rate (a slower sensor holds its last sample).
"""

from __future__ import annotations

import numpy as np
from pydantic import Field

from hgcli.api import (
    KinematicsSnapshot,
    NonFiniteSampleError,
    PluginContext,
    RobotState,
    Strict,
    Vec3,
    Wrench,
    WrenchSample,
    WrenchSource,
)


class FTConfig(Strict):
    force_noise: float = Field(0.05, ge=0.0, description="per-sample std [N]")
    torque_noise: float = Field(0.002, ge=0.0, description="per-sample std [N m]")
    force_bias: Vec3 = [0.0, 0.0, 0.0]
    torque_bias: Vec3 = [0.0, 0.0, 0.0]
    rate_hz: float | None = Field(None, gt=0.0, description="sample rate; default every tick")
    nan_at: float | None = Field(
        None, ge=0.0, description="fault injection: a NaN sample at this time [s] (tests, dry runs)"
    )


class FlangeFTSource(WrenchSource):
    """Reads the robot's flange sensor (``RobotDriver.flange_wrench``)."""

    Config = FTConfig

    def __init__(self, config: FTConfig, context: PluginContext) -> None:  # type: ignore[override]
        super().__init__(config, context)
        self.cfg = config
        self.rng = np.random.default_rng(context.seed + 2)
        self._last: WrenchSample | None = None
        self._bias = np.concatenate([config.force_bias, config.torque_bias])
        self._sigma = np.repeat([config.force_noise, config.torque_noise], 3)

    def read(self, state: RobotState, kin: KinematicsSnapshot) -> WrenchSample:
        period = 1.0 / self.cfg.rate_hz if self.cfg.rate_hz else 0.0
        if self._last is not None and state.time - self._last.time < period - 1e-9:
            return self._last._replace(fresh=False)
        raw = self.robot.flange_wrench()
        w = raw.wrench.as_array() + self._bias + self.rng.normal(0.0, 1.0, 6) * self._sigma
        if self.cfg.nan_at is not None and state.time >= self.cfg.nan_at:
            w[2] = np.nan
        if not np.isfinite(w).all():  # np.all's dispatch costs more than the test
            raise NonFiniteSampleError("flange F/T", w.tolist())
        self._last = WrenchSample(Wrench.from_array(w), raw.time)
        return self._last
