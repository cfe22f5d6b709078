"""The `joint-torque` source's compiled estimate against its numpy, the specification.

With ``engine = "compiled"`` the source runs ``fused.joint_torque_kernel``; on random Jacobians
(some with singular values below the cutoff, which the estimate drops), torques, offsets,
sensor poses and filter steps, a run of readings must give the numpy source's wrenches to
rounding. The same kernel run uncompiled (plain Python) tells a bug of the kernel from one of
the compilation.
"""

from __future__ import annotations

import numpy as np
import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

from hgcli.config import ToolConfig
from hgcli.core import fused
from hgcli.core.snapshot import KinematicsSnapshot
from hgcli.core.spatial import exp_so3
from hgcli.errors import NonFiniteSampleError
from hgcli.plugin_api import PluginContext, RobotState
from hgcli.robot_model import read_robot_model
from plugins.hg_jointtorque.source import JointTorqueConfig, JointTorqueWrenchSource

MODEL = read_robot_model()


class _Robot:
    robot_model = MODEL


def _source(engine: str, bias: np.ndarray | None, cutoff: float, cutoff_hz: float
            ) -> JointTorqueWrenchSource:  # fmt: skip
    tool = ToolConfig(mass=1.0, com=[0.0, 0.0, 0.05],
                      joint_torque_bias=None if bias is None else bias.tolist())  # fmt: skip
    src = JointTorqueWrenchSource(JointTorqueConfig(sigma_cutoff=cutoff, cutoff_hz=cutoff_hz),
                                  PluginContext(tool=tool, period=0.001, engine=engine))
    src.bind(_Robot())  # type: ignore[arg-type]
    return src


def _case(seed: int, dropped: int) -> tuple[list[KinematicsSnapshot], list[np.ndarray]]:
    """Three ticks of snapshots and torques; the Jacobians' singular values in [0.05, 2], the
    ``dropped`` smallest of them at or below the cutoff (0.01)."""
    rng = np.random.default_rng(seed)
    n = MODEL.n_joints
    kins, taus = [], []
    for _ in range(3):
        U, _r = np.linalg.qr(rng.normal(size=(6, 6)))
        V, _r = np.linalg.qr(rng.normal(size=(n, n)))
        s = rng.uniform(0.05, 2.0, size=6)
        s[:dropped] = rng.uniform(0.0, 0.009, size=dropped)
        J = U @ np.diag(s) @ V[:, :6].T
        R = exp_so3(rng.normal(size=3))
        kins.append(KinematicsSnapshot(rng.normal(size=n), rng.normal(size=3), exp_so3(
            rng.normal(size=3)), rng.normal(size=3), R, J))  # fmt: skip
        taus.append(rng.normal(scale=5.0, size=n))
    return kins, taus


def _read(src: JointTorqueWrenchSource, kins: list[KinematicsSnapshot],
          taus: list[np.ndarray]) -> np.ndarray:  # fmt: skip
    out = []
    for i, (kin, tau) in enumerate(zip(kins, taus, strict=True)):
        sample = src.read(RobotState(0.001 * i, kin.q, tau, tau), kin)
        out.append(sample.wrench.as_array())
    return np.array(out)


@settings(max_examples=60, deadline=None, suppress_health_check=[HealthCheck.too_slow])
@given(seed=st.integers(0, 2**31), dropped=st.integers(0, 2), biased=st.booleans(),
       cutoff_hz=st.sampled_from([1.0, 20.0, 1e6]))  # fmt: skip
def test_the_compiled_estimate_is_the_numpy_one(seed: int, dropped: int, biased: bool,
                                                cutoff_hz: float) -> None:  # fmt: skip
    kins, taus = _case(seed, dropped)
    bias = np.random.default_rng(seed + 1).normal(scale=0.5, size=MODEL.n_joints) if biased \
        else None  # fmt: skip
    numpy_w = _read(_source("numpy", bias, 0.01, cutoff_hz), kins, taus)
    compiled_w = _read(_source("compiled", bias, 0.01, cutoff_hz), kins, taus)
    scale = max(1.0, float(np.abs(numpy_w).max()))
    assert np.abs(compiled_w - numpy_w).max() <= 1e-12 * scale  # measured 3e-14 (300 cases)


def test_a_compiled_source_that_dropped_the_offsets_would_be_caught() -> None:
    """The negative control: the comparison above fails for a kernel that ignored the torque
    offsets (the same source without them) or kept a singular value below the cutoff."""
    kins, taus = _case(7, 1)
    bias = np.full(MODEL.n_joints, 0.3)
    numpy_w = _read(_source("numpy", bias, 0.01, 20.0), kins, taus)
    assert np.abs(_read(_source("compiled", None, 0.01, 20.0), kins, taus) - numpy_w).max() > 1e-3
    kept = _read(_source("compiled", bias, 0.0, 20.0), kins, taus)
    assert np.abs(kept - numpy_w).max() > 1e-3


def test_the_kernel_uncompiled_gives_what_it_gives_compiled() -> None:
    kins, taus = _case(11, 1)
    compiled_src = _source("compiled", None, 0.01, 20.0)
    compiled_w = _read(compiled_src, kins, taus)
    n = MODEL.n_joints
    P = fused.joint_torque_params(n, 0.01, compiled_src._alpha)
    B, W, out = np.empty((n, 6)), np.empty((6, 6)), np.zeros(6)
    plain = []
    for kin, tau in zip(kins, taus, strict=True):
        fused.joint_torque_kernel(P, kin.J_base_tcp, tau, kin.R_base_sensor, kin.p_base_tcp,
                                  kin.p_base_sensor, B, W, out)  # fmt: skip
        plain.append(out.copy())
    np.testing.assert_array_equal(np.array(plain), compiled_w)


@pytest.mark.parametrize("engine", ["numpy", "compiled"])
def test_a_non_finite_torque_is_refused_and_the_filter_keeps_its_value(engine: str) -> None:
    kins, taus = _case(5, 0)
    src = _source(engine, None, 0.01, 20.0)
    first = _read(src, kins[:1], taus[:1])
    bad = taus[1].copy()
    bad[3] = np.nan
    with pytest.raises(NonFiniteSampleError, match="external joint torque"):
        src.read(RobotState(0.001, kins[1].q, bad, bad), kins[1])
    again = _read(_source(engine, None, 0.01, 20.0), kins[:1] * 2, taus[:1] * 2)[-1]
    # the reading after the refused one filters on from the first, as if it had not come
    after = _read(src, kins[:1], taus[:1])[-1]
    np.testing.assert_allclose(after, again, rtol=0, atol=1e-12)
    assert np.abs(first[-1]).max() > 0.0
