"""The `joint-torque` wrench source: w = (J^T)^+ tau_ext, in the tool's sensor frame.

The robot reports external joint torques tau_ext = J^T w (``RobotState.tau_external``); the
wrench at the TCP follows from the pseudo-inverse of J^T. Heavy damping of that inverse
under-reports the force (lambda = 0.2 gives 45-85 %, docs/calibration.md), so singular values
below ``sigma_cutoff`` are truncated instead, and the source reports sigma_min. The estimate is
then expressed like a flange sensor's reading (sensor frame of the tool config, moment about the
sensor origin), so the same gravity compensation applies. A low-pass filter (``cutoff_hz``)
takes the edge off the joint-torque noise.

The robot's external torques carry offsets: the torque sensors' zero and the part of the arm's
weight its own model gets wrong (a few per cent of the gravity torque), seen at the TCP as 2-3 N
and 0.5-1 N·m. ``hg calibrate --wrench joint-torque`` identifies one offset per joint with the
tool mounted (``joint_torque_bias`` in the tool file, the joint-space model of
``docs/calibration.md``), and this source subtracts it before the pseudo-inverse.

With the compiled engine (``PluginContext.engine``) the estimate runs as one compiled kernel,
``joint_torque_kernel`` of :mod:`hgcli.core.fused` (7-9 against 55-66 µs a read here,
docs/performance.md); the numpy of :meth:`JointTorqueWrenchSource.read` is its
specification, and ``tests/test_jointtorque_fast.py`` compares the two.
"""

from __future__ import annotations

from typing import Any

import numpy as np
from pydantic import Field

from hgcli.api import (
    ConfigError,
    KinematicsSnapshot,
    NonFiniteSampleError,
    PluginContext,
    RobotDriver,
    RobotState,
    Strict,
    Wrench,
    WrenchSample,
    WrenchSource,
    compiled_joint_torque,
    cross,
)


class JointTorqueConfig(Strict):
    sigma_cutoff: float = Field(0.01, ge=0.0, description="truncate singular values below this")
    cutoff_hz: float = Field(20.0, gt=0.0, description="first-order low-pass [Hz]")


def wrench_from_joint_torques(
    J: np.ndarray, tau_ext: np.ndarray, sigma_cutoff: float
) -> np.ndarray:
    """w = (J^T)^+ tau_ext with singular values below ``sigma_cutoff`` truncated.

    Args:
        J: 6 x n Jacobian at the point the wrench is wanted (base frame).
        tau_ext: external joint torques [N·m].
    """
    U, s, Vt = np.linalg.svd(J.T, full_matrices=False)  # J^T = U s Vt, n x 6
    inv = np.where(s > sigma_cutoff, 1.0 / np.where(s > 0, s, 1.0), 0.0)
    return Vt.T @ (inv * (U.T @ tau_ext))


class JointTorqueWrenchSource(WrenchSource):
    Config = JointTorqueConfig

    def __init__(self, config: JointTorqueConfig, context: PluginContext) -> None:  # type: ignore[override]
        super().__init__(config, context)
        self.cfg = config
        self._alpha = 1.0 - np.exp(-2 * np.pi * config.cutoff_hz * context.period)
        self._filtered: np.ndarray | None = None
        bias = context.tool.joint_torque_bias
        self.bias = None if bias is None else np.asarray(bias, dtype=float)
        self.compiled = context.engine == "compiled"

    def bind(self, robot: RobotDriver) -> None:
        super().bind(robot)
        n = robot.robot_model.n_joints
        if self.bias is not None and self.bias.size != n:
            raise ConfigError("tool file", [
                f"joint_torque_bias: {self.bias.size} values for a robot of {n} joints "
                "(calibrated on another robot?): run hg calibrate --wrench joint-torque"])
        if self.compiled:
            self._estimate = compiled_joint_torque(n, self.cfg.sigma_cutoff, self._alpha,
                                                   self.bias)  # fmt: skip

    def read(self, state: RobotState, kin: KinematicsSnapshot) -> WrenchSample:
        tau = np.asarray(state.tau_external, dtype=float)
        if self.compiled:
            estimate = self._estimate
            if not estimate(kin.J_base_tcp, tau, kin.R_base_sensor, kin.p_base_tcp,
                            kin.p_base_sensor):
                raise NonFiniteSampleError("external joint torque", tau.tolist())
            out = estimate.value
            return WrenchSample(Wrench(out[:3].copy(), out[3:].copy()), state.time)
        if not np.isfinite(tau).all():
            raise NonFiniteSampleError("external joint torque", tau.tolist())
        if self.bias is not None:
            tau = tau - self.bias
        w_tcp = wrench_from_joint_torques(kin.J_base_tcp, tau, self.cfg.sigma_cutoff)
        f_base = w_tcp[:3]
        # Moment about the sensor origin: tau_s = tau_tcp + (p_tcp - p_sensor) x f.
        m_base = w_tcp[3:] + cross(kin.p_base_tcp - kin.p_base_sensor, f_base)
        w = np.concatenate([kin.R_base_sensor.T @ f_base, kin.R_base_sensor.T @ m_base])
        if self._filtered is None:
            self._filtered = w
        else:
            self._filtered = self._filtered + self._alpha * (w - self._filtered)
        return WrenchSample(Wrench.from_array(self._filtered), state.time)

    def status(self) -> dict[str, Any]:
        return {"joint_torque_bias": None if self.bias is None else self.bias.tolist()}
