"""The simulator's and the recording's faster code gives the numbers (and bytes) of the code it
replaced: each old form is kept here as the oracle."""

from __future__ import annotations

import io
import math
from pathlib import Path

import mujoco
import numpy as np
import pytest
from hg_sim.hand import MAX_SUBSTEP, Hand, HandConfig, Intent
from hg_sim.operator import Operator
from hg_sim.robot import SimRobot
from hg_sim.twin import RobotGravityModel, TwinArm, as_slice

from hgcli import session
from hgcli.api import PluginContext, Truth, exp_so3, matrix_to_quat_wxyz, model_path_for
from hgcli.cli.common import default_scenario
from hgcli.core.spatial import _matrix_to_quat_wxyz_numpy
from hgcli.core.toolcheck import UnattendedMotion
from hgcli.recording import COLUMNS, RecordingWriter
from hgcli.sinks import truth_values

# ---- the old forms ------------------------------------------------------------------------


class OldSlidingMoments:
    """hgcli.core.toolcheck.SlidingMoments as it was: running sums on numpy arrays."""

    def __init__(self, window: int, size: int) -> None:
        if window < 1:
            raise ValueError("window must be at least 1")
        self._values = np.zeros((window, size))
        self._sum = np.zeros(size)
        self._sq = np.zeros(size)
        self._next = 0
        self._count = 0

    @property
    def full(self) -> bool:
        """Whether ``window`` vectors have been pushed."""
        return self._count == self._values.shape[0]

    def push(self, value: np.ndarray) -> None:
        """Add one vector; once full, the oldest leaves."""
        i = self._next
        if self.full:
            old = self._values[i]
            self._sum -= old
            self._sq -= old * old
        else:
            self._count += 1
        self._values[i] = value
        self._sum += value
        self._sq += value * value
        self._next = (i + 1) % self._values.shape[0]
        if self._next == 0:  # once a window: the exact sums again
            self._sum = self._values.sum(axis=0)
            self._sq = (self._values * self._values).sum(axis=0)

    def mean(self) -> np.ndarray:
        """Per component, over the vectors in the window (at least one pushed)."""
        return self._sum / self._count

    def std(self) -> np.ndarray:
        """Per component, ``np.std(window, axis=0)`` (ddof 0) up to rounding."""
        m = self._sum / self._count
        return np.sqrt(np.maximum(self._sq / self._count - m * m, 0.0))


class OldUnattendedMotion(UnattendedMotion):
    """UnattendedMotion's update as it was: numpy's norms on OldSlidingMoments (the
    reason's wording is the class's own)."""

    def __init__(self, *args: object, **kwargs: object) -> None:
        super().__init__(*args, **kwargs)  # type: ignore[arg-type]
        self._window = OldSlidingMoments(self._window._window, 3)  # type: ignore[assignment]

    def update(self, hand_force: np.ndarray, p_tcp: np.ndarray) -> str | None:
        """One tick; returns the reason once tripped (and keeps it), else None."""
        p = np.asarray(p_tcp, dtype=float)
        force = np.asarray(hand_force, dtype=float)
        self._window.push(force)
        if not self._hands_off_seen and self.rest_force is not None:
            self._hands_off_seen = bool(np.linalg.norm(force) < self.rest_force)
        if self._anchor is None:
            self._anchor = p.copy()
        self.distance = float(np.linalg.norm(p - self._anchor))
        if not self._window.full:
            return None  # not a window yet: no evidence either way, the anchor stays
        std = float(np.linalg.norm(self._window.std()))
        if std >= self.min_std and self._hands_off_seen:
            self._anchor = p.copy()
            self.distance = 0.0
        if self.reason is None and self.distance > self.max_distance:
            mean = float(np.linalg.norm(self._window.mean()))
            self.reason = self._trip_reason(std, mean)  # the message is not what changed
        return self.reason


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

    def _truth(self) -> Truth:
        p, R = self.tcp_pose()
        return Truth(p, _matrix_to_quat_wxyz_numpy(R), self._hand.copy() if self.operator else None)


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


class OlderTwinArm(OldTwinArm):
    """The twin before its per-step code was bound once: the physics step with _softness as it
    is, the reported state with the transmission torque of _softness and matrix_to_quat_wxyz."""

    def transmission_torque(self) -> np.ndarray:
        delta = self.data.qpos[self.ix.link_qpos]
        ddelta = self.data.qvel[self.ix.link_dof]
        return self.stiffness * delta * self._softness(delta) + (
            self.cfg.transmission_damping * ddelta)

    def state(self, time: float, events: tuple[str, ...], hand: np.ndarray | None):  # type: ignore[no-untyped-def]
        s = super().state(time, events, hand)
        R = self.data.site_xmat[self.tcp_site].reshape(3, 3)
        return s._replace(truth=s.truth._replace(quat_base_tcp=_matrix_to_quat_wxyz_numpy(R)))


def old_softness(stiffness: np.ndarray, delta: np.ndarray, softening: float,
                 softening_torque: float) -> np.ndarray:
    """TwinArm._softness as it is (and was)."""
    torque = np.abs(stiffness * delta)
    return 1.0 - softening * np.exp(-((torque / softening_torque) ** 2))


def old_tremor(t: float, terms: list, amplitude: float) -> np.ndarray:  # type: ignore[type-arg]
    """Operator._tremor as it was: 3-vectors."""
    out = np.zeros(3)
    for hz, phase, direction in terms:
        out += np.sin(2 * np.pi * hz * t + phase) * direction
    return amplitude / np.sqrt(len(terms)) * out


def old_off_axis_direction(op: Operator, t: float, main: np.ndarray) -> np.ndarray:
    """Operator._off_axis_direction as it was: its frequencies built at every call."""
    v = op._wander @ np.sin(2 * np.pi * np.array([0.11, 0.17, 0.23]) * t + op._wander_phase)
    v = v - np.dot(v, main) * main
    n = float(np.sqrt(np.dot(v, v)))
    return v / n if n > 1e-9 else np.zeros(3)


def old_regulate_loop(hand: Hand, n: int, h: float, follow: float, v_anchor: np.ndarray,
                      force: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Hand._regulate's integration as it was, on 3-vectors: (muscle, v_hand, stretch)."""
    cfg = hand.cfg
    k, m, d = cfg.stiffness, cfg.mass, cfg.damping
    muscle, v_hand, stretch = hand._muscle, hand._v_hand, hand._stretch
    for _ in range(n):
        muscle = muscle + follow * (force - muscle)
        spring = k * stretch + d * (v_hand - v_anchor)
        v_hand = v_hand + h * (muscle - spring) / m
        stretch = stretch + h * (v_hand - v_anchor)
    return muscle, v_hand, stretch


def old_truth_quat(q: np.ndarray) -> np.ndarray:
    """truth_values' quaternion as it was: normalised by np.linalg.norm."""
    q = np.asarray(q, dtype=float)
    q = q / np.linalg.norm(q)
    return q if q[0] >= 0 else -q


# ---- small forms, property tests ------------------------------------------------------------


def _matrices(rng: np.random.Generator, n: int) -> list[np.ndarray]:
    out = []
    for i in range(n):
        R = exp_so3(rng.normal(size=3) * rng.uniform(0.0, 3.3)) if i % 3 else rng.normal(
            size=(3, 3))
        if i % 7 == 0:
            R = np.diag(rng.choice([-1.0, 1.0], 3)) @ R if i % 2 else R.round(1)
        out.append(R)
    out += [np.eye(3), -np.eye(3), np.diag([1.0, -1.0, -1.0]), np.diag([-1.0, 1.0, -1.0]),
            np.diag([-1.0, -1.0, 1.0]), np.zeros((3, 3)), np.full((3, 3), np.nan),
            np.full((3, 3), np.inf)]
    return out


def test_the_float_quaternion_is_the_numpy_forms_bit_for_bit() -> None:
    old = _matrix_to_quat_wxyz_numpy  # the form before: the oracle
    with np.errstate(all="ignore"):
        for R in _matrices(np.random.default_rng(11), 6000):
            assert np.array_equal(matrix_to_quat_wxyz(R), old(R), equal_nan=True), R
        # Negative control: the quaternion of another rotation is seen.
        R = exp_so3(np.array([0.3, -0.2, 0.1]))
        assert not np.array_equal(matrix_to_quat_wxyz(R), old(R @ exp_so3(np.full(3, 1e-9))))


def test_the_truth_quaternion_is_normalised_as_before() -> None:
    rng = np.random.default_rng(12)
    for _ in range(3000):
        q = rng.normal(size=4) * 10.0 ** rng.integers(-3, 3)
        new = truth_values(Truth(np.zeros(3), q, None))[3:7]
        assert np.array_equal(new, old_truth_quat(q))
    assert not np.array_equal(truth_values(Truth(np.zeros(3), q, None))[3:7], q)


def test_the_twins_softening_is_softness_bit_for_bit() -> None:
    robot = _robot(SimRobot, "realistic")
    with robot:
        twin = robot._twin
        assert twin is not None and twin._fast
        rng = np.random.default_rng(13)
        cfg = twin.cfg
        for i in range(400):
            scale = 10.0 ** rng.uniform(-7, -1)
            twin.data.qpos[twin.ix.link_qpos] = rng.normal(size=7) * scale
            twin.data.qvel[twin.ix.link_dof] = rng.normal(size=7)
            if i == 0:
                twin.data.qpos[twin.ix.link_qpos] = [0.0, -0.0, 1e-300, -1e-300, 1.0, -1.0, 0.1]
            delta = twin.data.qpos[twin.ix.link_qpos]
            old = twin.stiffness * delta * old_softness(
                twin.stiffness, delta, cfg.softening, cfg.softening_torque) + (
                cfg.transmission_damping * twin.data.qvel[twin.ix.link_dof])
            assert np.array_equal(twin.transmission_torque(), old)
            # The physics step's applied force on the link sides: 0 + lost, as it was.
            lost = twin.stiffness * delta * (1.0 - old_softness(
                twin.stiffness, delta, cfg.softening, cfg.softening_torque))
            expect = np.zeros(7)
            expect += lost
            q_before = twin.data.qpos.copy()
            qvel_before = twin.data.qvel.copy()
            twin._physics_step(twin.data.ctrl.copy())
            applied = twin.data.qfrc_applied[twin.ix.link_dof]
            assert np.array_equal(applied, expect)
            assert np.array_equal(np.signbit(applied), np.signbit(expect))
            twin.data.qpos[:] = q_before
            twin.data.qvel[:] = qvel_before
        # Negative control: without the softening the torque is another one.
        assert not np.array_equal(twin.transmission_torque(), twin.stiffness * delta + (
            cfg.transmission_damping * twin.data.qvel[twin.ix.link_dof]))


def test_the_tremor_and_the_wander_are_as_before() -> None:
    scenario = default_scenario("sim", "paper")
    from hg_sim.operator import Scenario

    from hgcli.api import load_config

    op = Operator(load_config(Scenario, scenario), 3)
    rng = np.random.default_rng(14)
    for _ in range(2000):
        t = float(rng.uniform(0.0, 100.0))
        amplitude = float(rng.uniform(0.0, 2.0))
        for terms in (op._tremor_f, op._tremor_m):
            assert np.array_equal(op._tremor(t, terms, amplitude),
                                  old_tremor(t, terms, amplitude))
        main = rng.normal(size=3)
        main /= np.sqrt(main @ main)
        assert np.array_equal(op._off_axis_direction(t, main),
                              old_off_axis_direction(op, t, main))
    assert not np.array_equal(op._tremor(t, op._tremor_f, 1.0),
                              old_tremor(t + 1e-6, op._tremor_f, 1.0))


def test_the_hands_regulation_is_as_before() -> None:
    rng = np.random.default_rng(15)
    hand = Hand(HandConfig.REALISTIC, 4, np.zeros(3))
    zero = np.zeros(3)
    hand._regulate(0.0, zero, Intent(zero, zero, zero, zero, 1.0, True, (), False))  # closes
    for _ in range(2000):
        hand._muscle, hand._v_hand, hand._stretch = (rng.normal(size=3) for _ in range(3))
        dt = float(rng.choice([1e-3, 4e-4, 2.5e-3, float(rng.uniform(1e-5, 3e-3))]))
        n = max(1, math.ceil(dt / MAX_SUBSTEP - 1e-9))
        h = dt / n
        follow = 1.0 - math.exp(-h / hand.cfg.regulation_time)
        v_anchor, force = rng.normal(size=3), rng.normal(size=3) * 20.0
        muscle, v_hand, stretch = old_regulate_loop(hand, n, h, follow, v_anchor, force)
        cfg = hand.cfg
        old = cfg.stiffness * stretch + cfg.damping * (v_hand - v_anchor)
        new = hand._regulate(dt, v_anchor, Intent(force, zero, zero, zero, 1.0, True, (), False))
        assert np.array_equal(new, old)
        assert np.array_equal(hand._muscle, muscle) and np.array_equal(hand._v_hand, v_hand)
        assert np.array_equal(hand._stretch, stretch)
    assert not np.array_equal(new, old * (1.0 + 1e-15) + 1e-300)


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
            out.append(np.concatenate([s.q, s.tau_measured, s.tau_external, s.truth.p_base_tcp,
                                       s.truth.quat_base_tcp, s.q_commanded]))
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
    monkeypatch.setattr("hg_sim.robot.TwinArm", OlderTwinArm)
    old_robot = _robot(SimRobot, "realistic")
    old = _play(old_robot, 300)
    assert isinstance(old_robot._twin, OlderTwinArm)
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


def _hand_then_steady(seed: int) -> tuple[np.ndarray, np.ndarray]:
    """Hand forces [N] and TCP positions [m] of 3000 ticks: a hand's varying push while the
    tool moves, a steady force (a wrong tool file's weight) while it keeps moving."""
    rng = np.random.default_rng(seed)
    t = np.arange(3000) * 1e-3
    force = np.outer(np.where(t < 1.0, 8.0, 0.0), [0.0, 1.0, 0.0])
    force += rng.normal(0.0, 0.04, (3000, 3))
    force[t < 1.0] += np.outer(0.5 * np.sin(2 * np.pi * 10.0 * t[t < 1.0]), [1.0, 0.3, -0.2])
    force[t < 0.05] = rng.normal(0.0, 0.04, (int((t < 0.05).sum()), 3))  # the hand takes hold
    force[t >= 1.5] += [0.0, 0.0, -2.5]
    p = np.outer(np.minimum(t, 1.0) * 0.05 + np.maximum(t - 1.5, 0.0) * 0.02, [0.0, 1.0, 0.0])
    p += [0.5, 0.0, 0.4]
    return force, p


@pytest.mark.parametrize("seed", [0, 1, 2])
def test_the_unattended_monitor_decides_as_before(seed: int) -> None:
    """The float monitor trips on the same tick as the numpy one, with the same distance (to
    rounding) and the same reason; its window's moments are np.std's. Negative control: a
    monitor that asks for more variation trips on another tick, so the tick tells them apart."""
    force, p = _hand_then_steady(seed)

    def run(monitor: UnattendedMotion) -> tuple[int | None, list[float]]:
        distances = []
        for k in range(len(force)):
            reason = monitor.update(force[k], p[k])
            distances.append(monitor.distance)
            if reason is not None:
                return k, distances
        return None, distances

    new = UnattendedMotion(0.01, 300, 0.15, rest_force=3.0)
    old = OldUnattendedMotion(0.01, 300, 0.15, rest_force=3.0)
    k_new, d_new = run(new)
    k_old, d_old = run(old)
    assert k_new is not None and k_new == k_old
    np.testing.assert_allclose(d_new, d_old, rtol=0.0, atol=1e-15)
    assert new.reason == old.reason
    np.testing.assert_allclose(new._window.std(), old._window.std(), rtol=1e-12, atol=1e-15)
    np.testing.assert_allclose(new._window.std(), force[k_new - 299 : k_new + 1].std(axis=0),
                               rtol=1e-9, atol=1e-12)
    k_other, _ = run(UnattendedMotion(0.01, 300, 2.0, rest_force=3.0))
    assert k_other != k_new
