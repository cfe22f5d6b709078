"""The simulator's and the recording's faster code gives the numbers (and bytes) of the code it
replaced: each old form is kept here as the oracle."""

from __future__ import annotations

import io
from pathlib import Path

import mujoco
import numpy as np
import pytest
from hg_sim.robot import SimRobot
from hg_sim.twin import RobotGravityModel, TwinArm, as_slice

from hgcli import session
from hgcli.api import PluginContext, model_path_for
from hgcli.cli.common import default_scenario
from hgcli.recording import COLUMNS, RecordingWriter

# ---- the old forms ------------------------------------------------------------------------


def old_gravity_torque(model: RobotGravityModel, q: np.ndarray) -> np.ndarray:
    """RobotGravityModel.torque as it was: a full mj_forward at rest."""
    model.data.qpos[:] = q
    model.data.qvel[:] = 0.0
    mujoco.mj_forward(model.model, model.data)
    return model.data.qfrc_bias.copy()


class OldIdealRobot(SimRobot):
    """The ideal profile's physics step as it was: one set-point per substep, in a loop."""

    def _advance(self) -> None:
        if self.operator is not None:
            self._apply_operator()
        n = self.cfg.substeps
        for i in range(1, n + 1):
            self.data.ctrl[:] = (
                self._ctrl_from + (self._ctrl_to - self._ctrl_from) * (i / n) + self._lead
            )
            mujoco.mj_step(self.model, self.data)


class OldTwinArm(TwinArm):
    """The twin's position loop as it was: gathers by index arrays, a full mj_forward for the
    gravity feed-forward at every physics step."""

    def advance(self) -> None:
        target = self.queue.pop(0)
        self.ctrl_from = self.ctrl_to
        self.ctrl_to = target - self.sensors.zero_offsets
        for i in range(1, self.substeps + 1):
            setpoint = self.ctrl_from + (self.ctrl_to - self.ctrl_from) * (i / self.substeps)
            self._physics_step(setpoint)

    def _physics_step(self, setpoint: np.ndarray) -> None:
        self.data.ctrl[:] = setpoint
        measured = self.data.qpos[self.ix.motor_qpos] + self.sensors.zero_offsets
        self.data.qfrc_applied[:] = 0.0
        self.data.qfrc_applied[self.ix.motor_dof] = old_gravity_torque(self.robot_model, measured)
        if self.cfg.softening:
            delta = self.data.qpos[self.ix.link_qpos]
            lost = self.stiffness * delta * (1.0 - self._softness(delta))
            self.data.qfrc_applied[self.ix.link_dof] += lost
        mujoco.mj_step(self.model, self.data)


# ---- the gravity model ----------------------------------------------------------------------


def test_the_gravity_torque_is_mj_forwards_bias_bit_for_bit() -> None:
    rng = np.random.default_rng(3)
    fast = RobotGravityModel(model_path_for(None), rng.uniform(-0.02, 0.02, 64))
    for _ in range(200):
        q = rng.uniform(-2.0, 2.0, 7)
        fast.inverse_dynamics(q, rng.normal(size=7), rng.normal(size=7))  # moves its state
        assert np.array_equal(fast.torque(q), old_gravity_torque(fast, q))
    # Negative control: the same arm moving has another bias (Coriolis): the comparison sees it.
    fast.data.qpos[:] = q
    fast.data.qvel[:] = 1.0
    mujoco.mj_forward(fast.model, fast.data)
    assert not np.allclose(fast.torque(q), fast.data.qfrc_bias, atol=1e-6)


def test_as_slice_selects_what_the_index_selects() -> None:
    v = np.arange(20.0)
    for index in ([0, 2, 4, 6], [1, 3, 5, 7, 9], [4, 5, 6], [3]):
        idx = np.array(index)
        assert np.array_equal(v[as_slice(idx)], v[idx])
    uneven = np.array([0, 1, 3])
    assert as_slice(uneven) is uneven  # not a progression: left as it is


# ---- whole robots, old against new ------------------------------------------------------------


def _robot(cls: type[SimRobot], profile: str) -> SimRobot:
    ctx = PluginContext(
        tool=session.load_tool("default"),
        period=0.001,
        seed=5,
        scenario=default_scenario("sim", "paper"),
    )
    return cls.from_options({"profile": profile, "settle_time": 0.05}, ctx)


def _play(robot: SimRobot, ticks: int, offset: float = 0.0) -> list[np.ndarray]:
    """Read and command a wandering target for ``ticks`` ticks; the states' numbers."""
    out = []
    with robot:
        q0 = robot.read().q.copy()
        for i in range(ticks):
            s = robot.read()
            out.append(np.concatenate([s.q, s.tau_measured, s.tau_external, s.truth.p_base_tcp]))
            robot.command(q0 + 0.02 * np.sin(0.01 * i + np.arange(7)) + offset)
    return out


def test_the_ideal_arm_steps_as_before() -> None:
    new = _play(_robot(SimRobot, "ideal"), 300)
    old = _play(_robot(OldIdealRobot, "ideal"), 300)
    assert all(np.array_equal(a, b) for a, b in zip(new, old, strict=True))
    # Negative control: a command one part in 1e12 off is seen.
    off = _play(_robot(OldIdealRobot, "ideal"), 300, offset=1e-12)
    assert not all(np.array_equal(a, b) for a, b in zip(new, off, strict=True))


def test_the_twin_steps_as_before(monkeypatch: pytest.MonkeyPatch) -> None:
    new = _play(_robot(SimRobot, "realistic"), 300)
    monkeypatch.setattr("hg_sim.robot.TwinArm", OldTwinArm)
    old_robot = _robot(SimRobot, "realistic")
    old = _play(old_robot, 300)
    assert isinstance(old_robot._twin, OldTwinArm)
    assert all(np.array_equal(a, b) for a, b in zip(new, old, strict=True))
    off = _play(_robot(SimRobot, "realistic"), 300, offset=1e-12)
    assert not all(np.array_equal(a, b) for a, b in zip(new, off, strict=True))


# ---- the recording's rows -----------------------------------------------------------------------


def _rows(rng: np.random.Generator, n: int) -> np.ndarray:
    rows = rng.normal(size=(n, len(COLUMNS))) * 10.0 ** rng.integers(-300, 300, (n, len(COLUMNS)))
    rows[0, :6] = [np.nan, np.inf, -np.inf, -0.0, 5e-324, 1.7976931348623157e308]
    rows[1] = np.arange(len(COLUMNS))  # integers
    return rows


def test_rows_are_written_as_np_savetxt_wrote_them(tmp_path: Path) -> None:
    rows = _rows(np.random.default_rng(0), 600)
    with RecordingWriter(tmp_path / "r.csv", {}, block=250) as w:
        for row in rows:
            w.write(row)
    body = (tmp_path / "r.csv").read_bytes().split(b"\n", 2)[2]
    buf = io.StringIO()
    np.savetxt(buf, rows, fmt="%.17g", delimiter=",")
    assert body == buf.getvalue().encode()
    # Negative control: one digit fewer is another file.
    buf16 = io.StringIO()
    np.savetxt(buf16, rows, fmt="%.16g", delimiter=",")
    assert body != buf16.getvalue().encode()
