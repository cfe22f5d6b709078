"""The calibration run with mock plugins (no physics): the whole pipeline, its refusals and
its failure handling — nothing written, the robot held where it was."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest

from hgcli import session
from hgcli.calibration import run as calibration_run
from hgcli.calibration.errors import (
    CalibrationAborted,
    CalibrationError,
    IllConditionedError,
    NotAtRestError,
    ResidualError,
    UnreachablePoseError,
)
from hgcli.calibration.procedure import MotionSettings
from hgcli.config import ToolConfig, load
from hgcli.core import payload
from hgcli.core.compensation import STANDARD_GRAVITY
from hgcli.errors import WrenchSourceError
from hgcli.plugin_api import WrenchSample
from hgcli.testing import (
    HOME_DEG,
    MockRobot,
    MockRobotConfig,
    ScriptedWrenchConfig,
    ScriptedWrenchSource,
)

DATA = Path(__file__).resolve().parent / "data"
FAST = MotionSettings(speed_fraction=1.0, max_acceleration=10.0, settle_s=0.01, average_s=0.05)
F0, T0 = np.array([0.8, -0.5, 1.2]), np.array([0.02, -0.01, 0.015])
SIGMA = np.repeat([0.05, 0.002], 3)


class ShakingRobot(MockRobot):
    """A mock robot whose joints oscillate 1 mrad at 5 Hz about the command (never at rest)."""

    def read(self):  # noqa: ANN201
        s = super().read()
        shake = 1e-3 * np.sin(2 * np.pi * 5.0 * s.time)
        self._state = s._replace(q=s.q + shake)
        return self._state


class Rig:
    """Mock robot + scripted sensor that reads a physical tool; records what happened."""

    def __init__(self, physical: ToolConfig, seed: int = 0, sign: float = 1.0) -> None:
        self.robot_class: type[MockRobot] = MockRobot
        self.physical = physical
        self.rng = np.random.default_rng(seed)
        self.sign = sign
        self.touch: tuple[float, float, np.ndarray] | None = None  # t0, t1, extra wrench
        self.stop_at: float | None = None
        self.stale_at: float | None = None
        self.robot: MockRobot | None = None

    def wrench(self, state, kin) -> np.ndarray | Exception:
        if self.stop_at is not None and state.time >= self.stop_at:
            return WrenchSourceError("sensor connection lost")
        g = kin.R_base_sensor.T @ STANDARD_GRAVITY
        w = payload.tool_wrench_in_sensor(g, self.physical.mass, np.asarray(self.physical.com),
                                          F0, T0)[0]
        w = self.sign * w + self.rng.normal(size=6) * SIGMA
        if self.touch is not None and self.touch[0] <= state.time < self.touch[1]:
            w = w + self.touch[2]
        return w

    def make_plugins(self, robot_name, wrench_name, context, robot_options, wrench_options):
        self.robot = self.robot_class(MockRobotConfig(), context)
        rig = self

        class Source(ScriptedWrenchSource):
            def read(self, state, kin):  # noqa: ANN001
                sample = super().read(state, kin)
                if rig.stale_at is not None and state.time >= rig.stale_at:
                    return WrenchSample(sample.wrench, rig.stale_at, fresh=False)
                return sample

        source = Source(ScriptedWrenchConfig(), context, script=self.wrench)
        return session.Plugins(self.robot, source)


@pytest.fixture
def rig(monkeypatch) -> Rig:
    r = Rig(session.load_tool(str(DATA / "tool_medium.toml")))
    monkeypatch.setattr(calibration_run.session, "make_plugins", r.make_plugins)
    return r


def believed(physical: ToolConfig) -> ToolConfig:
    return physical.model_copy(update={"mass": 1.0, "com": [0.0, 0.0, 0.05], "name": "guess"})


def request(rig: Rig, tmp_path: Path, **kw) -> calibration_run.CalibrateRequest:
    args = {"robot": "mock", "wrench": "scripted", "tool": believed(rig.physical),
            "out": tmp_path / "run", "motion": FAST, "period": 0.004}
    args.update(kw)
    return calibration_run.CalibrateRequest(**args)


def assert_nothing_written(tmp_path: Path) -> None:
    assert not (tmp_path / "run").exists()


def assert_never_moved(robot: MockRobot | None) -> None:
    """Nothing but the hold at the start pose while the poses were planned."""
    if robot is not None:
        home = np.deg2rad(HOME_DEG)
        assert all(np.array_equal(q, home) for q in robot.commands)
        assert len(robot.holds) == 1


def test_full_calibration_identifies_the_tool_and_writes_the_file(rig: Rig, tmp_path: Path) -> None:
    progress: list[tuple[float, float, str]] = []
    outcome = calibration_run.run_calibrate(request(rig, tmp_path, progress=lambda *a:
                                                    progress.append(a)))
    tool = load(ToolConfig, outcome.tool_file)
    assert outcome.tool_file == tmp_path / "run" / "tool.toml"
    # Noise 0.05 N / 2 mN·m over 50 samples, 12 poses: grams and tenths of millimetres.
    assert tool.mass == pytest.approx(1.6, abs=0.005)
    np.testing.assert_allclose(tool.com, rig.physical.com, atol=0.5e-3)
    np.testing.assert_allclose(tool.force_bias, F0, atol=0.02)
    np.testing.assert_allclose(tool.torque_bias, T0, atol=1e-3)
    # Everything not identified is the believed tool's.
    assert tool.name == "guess"
    assert tool.sensor == rig.physical.sensor and tool.tcp == rig.physical.tcp
    assert tool.calibration["model"] == "wrench" and tool.calibration["poses"] == 12
    est = outcome.report["estimate"]
    assert abs(est["mass_kg"] - 1.6) < 5 * est["mass_std_kg"] + 1e-4
    assert set(est["residual_rms"]) == {"fx", "fy", "fz", "tx", "ty", "tz"}
    assert est["condition_number"] < 2.0
    assert (tmp_path / "run" / "report.json").exists()
    assert (tmp_path / "run" / "report.txt").exists()
    assert "mass" in outcome.text and "condition" in outcome.text
    # Progress was reported, monotonic, ending at the total.
    done = [p[0] for p in progress]
    assert done == sorted(done) and progress[-1][0] == progress[-1][1] and len(progress) > 10
    # The robot went smoothly: no command step above the speed limit.
    commands = np.array(rig.robot.commands)
    step = np.abs(np.diff(commands, axis=0)).max(axis=0) / 0.004
    assert np.all(step <= session.joint_limits(rig.robot).qdot_max * FAST.speed_fraction * 1.001)


def test_output_replaces_an_existing_tool_file(rig: Rig, tmp_path: Path) -> None:
    target = tmp_path / "mine.toml"
    target.write_text((DATA / "tool_light.toml").read_text())
    outcome = calibration_run.run_calibrate(request(rig, tmp_path, output=target))
    assert outcome.tool_file == target
    assert load(ToolConfig, target).mass == pytest.approx(1.6, abs=0.005)
    assert not (tmp_path / "run" / "tool.toml").exists()


def test_bias_only_keeps_mass_and_com(rig: Rig, tmp_path: Path) -> None:
    known = rig.physical.model_copy(update={"calibration": {"model": "wrench", "poses": 12}})
    outcome = calibration_run.run_calibrate(request(rig, tmp_path, tool=known, bias_only=True))
    tool = load(ToolConfig, outcome.tool_file)
    assert tool.mass == known.mass and tool.com == known.com
    np.testing.assert_allclose(tool.force_bias, F0, atol=0.03)
    np.testing.assert_allclose(tool.torque_bias, T0, atol=2e-3)
    assert tool.calibration["poses"] == 12 and tool.calibration["bias_poses"] == 2
    assert len(outcome.report["poses"]) == 2
    assert "bias only" in outcome.text


def test_bias_only_with_a_wrong_mass_is_refused(rig: Rig, tmp_path: Path) -> None:
    wrong = rig.physical.model_copy(update={"mass": 1.3})
    with pytest.raises(ResidualError, match="known mass or centre of mass is out of date"):
        calibration_run.run_calibrate(request(rig, tmp_path, tool=wrong, bias_only=True))
    assert_nothing_written(tmp_path)


def test_unreachable_pose_file_refuses_before_moving(rig: Rig, tmp_path: Path) -> None:
    with pytest.raises(UnreachablePoseError, match=r"pose 2 \(far away\)"):
        calibration_run.run_calibrate(request(rig, tmp_path,
                                              pose_file=DATA / "poses_unreachable.toml"))
    assert_never_moved(rig.robot)
    assert_nothing_written(tmp_path)


def test_one_direction_pose_file_refuses_before_moving(rig: Rig, tmp_path: Path) -> None:
    with pytest.raises(IllConditionedError, match="only 1 distinct gravity direction.*"
                                                  "no pose has gravity near sensor"):
        calibration_run.run_calibrate(request(rig, tmp_path,
                                              pose_file=DATA / "poses_one_direction.toml"))
    assert_never_moved(rig.robot)
    assert_nothing_written(tmp_path)


def test_sensor_error_mid_way_holds_the_robot_and_writes_nothing(rig: Rig, tmp_path: Path) -> None:
    rig.stop_at = 2.0
    with pytest.raises(CalibrationAborted, match="wrench source failed at pose .*sensor "
                                                 "connection lost; the robot holds where it is"):
        calibration_run.run_calibrate(request(rig, tmp_path))
    robot = rig.robot
    assert len(robot.holds) == 2  # at the start while planning, and when the sensor failed
    # Held at the command it had when the sensor failed, mid-move: it stopped where it was.
    np.testing.assert_allclose(robot.holds[-1], robot.commands[-2])
    assert not np.allclose(robot.holds[-1], robot.holds[0])
    np.testing.assert_allclose(robot.commands[-1], robot.holds[-1])
    assert_nothing_written(tmp_path)


def test_sensor_that_stops_streaming_is_noticed(rig: Rig, tmp_path: Path) -> None:
    rig.stale_at = 3.0
    stale = r"newest sample is \d+\.\d ms old \(limit 250\.0 ms\)"
    with pytest.raises(CalibrationAborted, match=r"wrench source failed at pose .*: " + stale):
        calibration_run.run_calibrate(request(rig, tmp_path))
    assert len(rig.robot.holds) == 2
    assert_nothing_written(tmp_path)


def test_robot_failure_mid_way_is_reported(monkeypatch, rig: Rig, tmp_path: Path) -> None:
    original = rig.make_plugins

    def failing(*args):  # noqa: ANN002
        plugins = original(*args)
        plugins.robot.cfg = MockRobotConfig(fail_after=1500)
        return plugins

    monkeypatch.setattr(calibration_run.session, "make_plugins", failing)
    with pytest.raises(CalibrationAborted, match="robot failed at .*mock connection lost"):
        calibration_run.run_calibrate(request(rig, tmp_path))
    assert_nothing_written(tmp_path)


def test_touched_during_sampling_is_refused(rig: Rig, tmp_path: Path) -> None:
    # A hand pressing 3 N on the tool for a while, into one or two poses' sampling windows.
    rig.touch = (4.0, 9.0, np.array([3.0, 0.0, 0.0, 0.0, 0.15, 0.0]))
    with pytest.raises((ResidualError, NotAtRestError), match="touched"):
        calibration_run.run_calibrate(request(rig, tmp_path,
                                              motion=MotionSettings(**{**vars(FAST),
                                                                       "average_s": 0.3})))
    assert_nothing_written(tmp_path)


def test_steady_push_through_the_whole_run_shows_in_the_residuals(rig: Rig, tmp_path: Path) -> None:
    rig.touch = (0.0, 1e9, np.array([2.0, -1.0, 0.0, 0.0, 0.0, 0.0]))  # fixed in the sensor frame
    # A wrench fixed in the sensor frame is indistinguishable from a bias: accepted, as it must.
    outcome = calibration_run.run_calibrate(request(rig, tmp_path))
    np.testing.assert_allclose(outcome.tool.force_bias, F0 + [2.0, -1.0, 0.0], atol=0.02)


def test_push_fixed_in_the_base_frame_is_refused(monkeypatch, rig: Rig, tmp_path: Path) -> None:
    # A cable pulling 2 N sideways in the base frame: not a bias, not gravity.
    wrench = rig.wrench

    def pulled(state, kin):  # noqa: ANN001
        w = wrench(state, kin)
        w[:3] += kin.R_base_sensor.T @ np.array([0.0, 2.0, 0.0])
        return w

    rig.wrench = pulled  # type: ignore[method-assign]
    with pytest.raises(ResidualError, match=r"residuals far above the sensor noise \(f"):
        calibration_run.run_calibrate(request(rig, tmp_path))
    assert_nothing_written(tmp_path)


def test_robot_not_at_rest_while_sampling_is_refused(rig: Rig, tmp_path: Path) -> None:
    rig.robot_class = ShakingRobot
    with pytest.raises(NotAtRestError, match=r"pose 1 \(tool down\): the robot moved while "
                                             r"sampling \(joint speed up to 0\.0\d+ rad/s, "
                                             r"allowed 0\.01\)"):
        calibration_run.run_calibrate(request(rig, tmp_path))
    assert_nothing_written(tmp_path)


def test_opposite_sign_convention_is_refused(rig: Rig, tmp_path: Path) -> None:
    rig.sign = -1.0
    with pytest.raises(CalibrationError, match="mass .* is not positive"):
        calibration_run.run_calibrate(request(rig, tmp_path))
    assert_nothing_written(tmp_path)


def test_output_folder_is_made_but_an_impossible_one_refuses_before_moving(
        rig: Rig, tmp_path: Path) -> None:
    from hgcli.errors import ConfigError

    outcome = calibration_run.run_calibrate(request(rig, tmp_path,
                                                    output=tmp_path / "new" / "t.toml"))
    assert outcome.tool_file.exists()
    blocker = tmp_path / "a-file"
    blocker.write_text("")
    rig.robot = None
    with pytest.raises(ConfigError, match="a-file is not a writable folder"):
        calibration_run.run_calibrate(request(rig, tmp_path / "second",
                                              output=blocker / "t.toml"))
    assert rig.robot is None  # refused before the plugins were even made
    assert not (tmp_path / "second").exists()


def test_a_second_calibration_into_the_same_folder_is_refused_before_moving(
        rig: Rig, tmp_path: Path) -> None:
    """The run lock (hgcli.runlock): while one calibration holds RUN, another is refused in one
    line naming it, before its robot is made; the first one's files are untouched."""
    from hgcli.runlock import LOCK_NAME, RunFolderBusyError, RunLock

    first = calibration_run.run_calibrate(request(rig, tmp_path))
    written = {p.name: p.read_bytes() for p in first.run_dir.iterdir()}
    assert LOCK_NAME not in written  # released at the end
    rig.robot = None
    with RunLock(tmp_path / "run", "calibrate"), pytest.raises(
            RunFolderBusyError, match=r"run: in use by another run \(pid=\d+ .*hg calibrate"):
        calibration_run.run_calibrate(request(rig, tmp_path))
    assert rig.robot is None  # refused before the plugins were made
    assert {p.name: p.read_bytes() for p in first.run_dir.iterdir()} == written


def test_a_refused_calibration_leaves_no_folder_made_for_its_lock(
        rig: Rig, tmp_path: Path) -> None:
    from hgcli.runlock import RunFolderBusyError, RunLock

    with RunLock(tmp_path / "run", "calibrate"):  # negative control: the lock is held
        with pytest.raises(RunFolderBusyError):
            calibration_run.run_calibrate(request(rig, tmp_path))
        assert (tmp_path / "run").exists()
    (tmp_path / "run").rmdir()  # the test's RunLock made it
    rig.sign = -1.0
    with pytest.raises(CalibrationError):
        calibration_run.run_calibrate(request(rig, tmp_path))
    assert_nothing_written(tmp_path)
