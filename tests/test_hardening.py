"""Hard limits and faults that no configuration switches off (docs/safety.md)."""

from __future__ import annotations

from dataclasses import replace

import numpy as np
import pytest

from hgcli import session
from hgcli.core import compensation, controller
from hgcli.core.spatial import Wrench
from hgcli.robot_model import read_limits

HOME = np.deg2rad([0.0, 30.0, 0.0, -90.0, 0.0, 60.0, 0.0])


@pytest.fixture(scope="module")
def params(tool, guide_config):
    return session.control_params(guide_config, tool, read_limits())


def raw_reading(kin, params, f_hand_base) -> Wrench:
    """The sensor's reading for a hand force (base frame, at the grip point) on the tool."""
    R = kin.R_base_sensor
    g = compensation.tool_gravity_wrench_in_sensor(R, params.tool)
    f_s = R.T @ f_hand_base
    m_s = np.cross(params.grip_in_sensor, f_s)
    return Wrench(g.force + f_s + params.tool.force_bias, g.torque + m_s + params.tool.torque_bias)


def drive(kinematics, p, ticks: int, offset: np.ndarray, force: np.ndarray):
    """Run the law ``ticks`` ticks on an arm measured ``offset`` [rad] away from the command
    (a large hold error) with a hand force; returns the joint commands, one row per tick."""
    kin = kinematics.compute(HOME)
    state = controller.initial_state(kin, HOME, p, raw_reading(kin, p, force))
    commands = [HOME.copy()]
    twists = []
    for _ in range(ticks):
        kin = kinematics.compute(state.q_cmd + offset)
        kin_cmd = kinematics.compute(state.q_cmd)  # as the loop's ControlLaw does
        out = controller.step(state, raw_reading(kin, p, force), kin, p, None, kin_cmd)
        state = out.state
        commands.append(out.q_command)
        twists.append(out.twist.as_array())
    return np.array(commands), np.array(twists)


@pytest.mark.parametrize("stiffness", [12.0, 1.0, 1e-12])
def test_joint_speed_never_exceeds_its_limit_with_the_hold_and_feedforward(
    kinematics, params, stiffness
) -> None:
    """A low joint-stiffness estimate makes the deflection feed-forward huge, a measured pose
    far from the command makes the hold correction huge: the command sent still moves each
    joint at most at its limit and the TCP at most at its caps."""
    n = params.ik.qdot_max.size
    p = replace(
        params,
        feedforward=controller.FeedforwardParams(np.full(n, stiffness), 2.0, 0.2),
    )
    offset = np.deg2rad([0.0, 4.0, 0.0, -6.0, 0.0, 5.0, 0.0])
    commands, twists = drive(kinematics, p, 200, offset, np.array([0.0, 40.0, 10.0]))
    qdot = np.diff(commands, axis=0) / p.dt
    ratio = np.max(np.abs(qdot) / p.ik.qdot_max)
    assert ratio <= 1.0 + 1e-9, f"peak joint speed {100 * ratio:.0f} % of its limit"
    assert np.all(np.linalg.norm(twists[:, :3], axis=1) <= p.admittance.max_tcp_speed + 1e-12)
    assert np.all(
        np.linalg.norm(twists[:, 3:], axis=1) <= p.admittance.max_tcp_angular_speed + 1e-12
    )


@pytest.mark.parametrize("stiffness", [1e3, 1e4])
def test_tcp_speed_of_the_command_sent_stays_within_the_caps(kinematics, params, stiffness) -> None:
    """With a stiffness estimate the config accepts (>= 1e3 N m/rad), the TCP of the command
    sent (forward kinematics, finite differences) moves at most at the caps."""
    n = params.ik.qdot_max.size
    p = replace(params, feedforward=controller.FeedforwardParams(np.full(n, stiffness), 2.0, 0.2))
    offset = np.deg2rad([0.0, 4.0, 0.0, -6.0, 0.0, 5.0, 0.0])
    commands, _ = drive(kinematics, p, 200, offset, np.array([0.0, 40.0, 10.0]))
    p_tcp = np.array([kinematics.compute(q).p_base_tcp for q in commands])
    speed = np.linalg.norm(np.diff(p_tcp, axis=0), axis=1) / p.dt
    assert speed.max() > 0.5 * p.admittance.max_tcp_speed
    assert speed.max() <= p.admittance.max_tcp_speed * 1.02  # 2 %: J's first order over a step


def test_hold_correction_is_capped_at_the_tcp_speed(kinematics, params) -> None:
    """A 50 mm hold error at a gain of 30/s asks 1.5 m/s: the commanded twist stays at the
    cap (negative control of the test above: without feed-forward, the hold alone)."""
    p = replace(params, feedforward=None)
    offset = np.deg2rad([0.0, 3.0, 0.0, 0.0, 0.0, 0.0, 0.0])
    _, twists = drive(kinematics, p, 5, offset, np.zeros(3))
    peak = np.max(np.linalg.norm(twists[:, :3], axis=1))
    assert peak > 0.5 * p.admittance.max_tcp_speed  # the hold asks for a lot
    assert peak <= p.admittance.max_tcp_speed + 1e-12


# --- configuration: hard bounds, strict numbers, contradictions, complete tool files ---------

from hgcli.config import GuideConfig, load_tool, validate  # noqa: E402
from hgcli.errors import ConfigError  # noqa: E402

LE = "Input should be less than or equal to"
NOT_A_NUMBER = "Value error, must be a number, not true or false"
STIFFNESS = "Value error, must be between 1000 and 1e+07"
SERVO = "Value error, must be between 50 and 1e+09"


@pytest.mark.parametrize(
    ("section", "values", "expected"),
    [
        ("watchdog", {"max_hand_force": 1e12}, f"watchdog.max_hand_force: {LE} 300"),
        ("watchdog", {"max_hand_torque": 1e3}, f"watchdog.max_hand_torque: {LE} 50"),
        ("watchdog", {"stale_wrench_s": 1e9}, f"watchdog.stale_wrench_s: {LE} 0.2"),
        ("watchdog", {"stale_state_ticks": 10**6}, f"watchdog.stale_state_ticks: {LE} 100"),
        ("watchdog", {"max_following_error_mm": 1e3},
         f"watchdog.max_following_error_mm: {LE} 50"),
        ("limits", {"max_tcp_speed": 3.0}, f"limits.max_tcp_speed: {LE} 1"),
        ("translation", {"threshold": 3.0, "damping": True},
         f"translation.damping: {NOT_A_NUMBER}"),
        ("hold", {"joint_stiffness": True}, f"hold.joint_stiffness: {NOT_A_NUMBER}"),
        ("hold", {"joint_stiffness": 12.0}, f"hold.joint_stiffness: {STIFFNESS}"),
        ("hold", {"joint_stiffness": 1e-12}, f"hold.joint_stiffness: {STIFFNESS}"),
        ("hold", {"servo_stiffness": 10.0}, f"hold.servo_stiffness: {SERVO}"),
        ("hold", {"servo_stiffness": [1e4, 1e12]}, f"hold.servo_stiffness: {SERVO}"),
        ("hold", {"servo_lag_coulomb": 1.0, "servo_lag_velocity": 0.0},
         "hold.servo_lag_coulomb: Value error, must be between 0 and 0.01 rad"),
        ("hold", {"servo_lag_coulomb": 0.0, "servo_lag_velocity": [0.01, 5.0]},
         "hold.servo_lag_velocity: Value error, must be between 0 and 0.2 s"),
        ("hold", {"servo_lag_coulomb": 0.001},
         "hold: Value error, servo_lag_coulomb without its pair"),
        ("watchdog", {"stale_state_ticks": True}, f"watchdog.stale_state_ticks: {NOT_A_NUMBER}"),
        ("limits", {"hard_margin_deg": 12.0},
         "limits: Value error, hard_margin_deg (12) must be below soft_margin_deg (10)"),
        ("limits", {"sigma_stop": 0.1},
         "limits: Value error, sigma_stop (0.1) must be below sigma_slow (0.08)"),
    ],
)
def test_a_config_beyond_a_hard_bound_is_refused_naming_the_field(
    section, values, expected
) -> None:
    with pytest.raises(ConfigError) as info:
        validate(GuideConfig, {section: values}, "guide.toml")
    assert expected in str(info.value)
    assert "\n" not in str(info.value)


def test_the_defaults_and_a_bool_where_a_bool_belongs_are_accepted() -> None:
    cfg = validate(GuideConfig, {"hold": {"deflection_feedforward": False}}, "guide.toml")
    assert cfg.hold.deflection_feedforward is False
    assert cfg.watchdog.max_following_error_mm == 20.0


@pytest.mark.parametrize("table", ["sensor", "tcp", "grip"])
def test_a_tool_file_without_its_sensor_tcp_or_grip_is_refused(tmp_path, table) -> None:
    text = (
        "mass = 1.0\ncom = [0.0, 0.0, 0.05]\ngrip = [0.0, 0.0, 0.05]\n"
        "[sensor]\nposition = [0.0, 0.0, 0.0]\n[tcp]\nposition = [0.0, 0.0, 0.1]\n"
    )
    complete = tmp_path / "complete.toml"
    complete.write_text(text)
    assert load_tool(str(complete)).mass == 1.0  # negative control
    lines = text.splitlines(keepends=True)
    if table == "grip":
        cut = "".join(line for line in lines if not line.startswith("grip"))
    else:
        start = lines.index(f"[{table}]\n")
        cut = "".join(lines[:start] + lines[start + 2 :])
    truncated = tmp_path / "cut.toml"
    truncated.write_text(cut)
    with pytest.raises(ConfigError, match=f"{table}: missing from the tool file"):
        load_tool(str(truncated))


# --- the following-error watchdog ---------------------------------------------------------

from hgcli import loop  # noqa: E402
from hgcli.plugin_api import PluginContext  # noqa: E402
from hgcli.testing import (  # noqa: E402
    MockRobot,
    MockRobotConfig,
    ScriptedWrenchConfig,
    ScriptedWrenchSource,
)


class LaggingRobot(MockRobot):
    """A mock robot whose servo moves only ``fraction`` of the way to each command (a servo
    stiffness near zero: the arm does not follow)."""

    fraction = 0.002

    def command(self, q: np.ndarray) -> None:
        super().command(q)
        previous = self.commands[-2] if len(self.commands) > 1 else self._q0
        self._q = previous + self.fraction * (np.asarray(q) - previous)
        self.commands[-1] = self._q.copy()


def run_push(tool, guide_config, robot_class, watchdog: loop.Watchdog):
    ctx = PluginContext(tool=tool, period=1e-3)
    robot = robot_class(MockRobotConfig(), ctx)
    params = session.control_params(guide_config, tool, read_limits())
    kin = session.make_kinematics(tool)

    def push(state, k):  # 40 N along base y at the grip point, on the resting tool
        return raw_reading(k, params, np.array([0.0, 40.0, 0.0])).as_array()

    source = ScriptedWrenchSource(ScriptedWrenchConfig(), ctx, push)
    with robot, source:
        out = loop.run(
            robot, source, kin, loop.ControlLaw(kin, params), [],
            should_stop=lambda s: "duration" if s.time >= 0.6 else None, watchdog=watchdog,
        )
    return robot, out


def test_a_robot_that_does_not_follow_is_held_and_the_run_fails(tool, guide_config) -> None:
    robot, out = run_push(tool, guide_config, LaggingRobot, loop.Watchdog(max_following_error=0.02))
    assert not out.ok
    assert out.reason.startswith("following error: the TCP is 2")  # 20.x mm
    assert "(limit 20 mm)" in out.reason
    assert len(robot.holds) == 1


def test_a_robot_that_follows_is_not_stopped(tool, guide_config) -> None:
    """Negative control: the same push on a robot that follows runs to its end."""
    robot, out = run_push(tool, guide_config, MockRobot, loop.Watchdog(max_following_error=0.02))
    assert out.ok and out.reason == "duration", out.reason
    assert not robot.holds


def test_the_following_error_cannot_be_set_beyond_its_hard_bound(tool, guide_config) -> None:
    _, out = run_push(tool, guide_config, LaggingRobot, loop.Watchdog(max_following_error=1e9))
    assert not out.ok and "(limit 50 mm)" in out.reason


# --- one run per run folder ---------------------------------------------------------------

import logging  # noqa: E402
import os  # noqa: E402
import subprocess  # noqa: E402
import sys  # noqa: E402

from hgcli.cli.main import main  # noqa: E402
from hgcli.runlock import LOCK_NAME, RunFolderBusyError, RunLock  # noqa: E402


def test_a_second_run_into_a_held_folder_is_refused_naming_the_first(tmp_path) -> None:
    with RunLock(tmp_path, "guide"):
        with pytest.raises(RunFolderBusyError) as info:
            RunLock(tmp_path, "guide").acquire()
        assert f"pid={os.getpid()}" in str(info.value) and "hg guide since" in str(info.value)
    assert not (tmp_path / LOCK_NAME).exists()  # released
    with RunLock(tmp_path, "guide"):  # negative control: free again
        pass


def test_a_stale_lock_of_a_dead_run_is_taken_over_with_a_warning(tmp_path, caplog) -> None:
    dead = subprocess.run([sys.executable, "-c", "import os; print(os.getpid())"],
                          capture_output=True, text=True, check=True)
    import socket

    (tmp_path / LOCK_NAME).write_text(
        f"pid={dead.stdout.strip()} host={socket.gethostname()} hg guide since then\n"
    )
    with caplog.at_level(logging.WARNING), RunLock(tmp_path, "guide"):
        assert f"pid={os.getpid()}" in (tmp_path / LOCK_NAME).read_text()
    assert "taking over the lock" in caplog.text


def test_hg_guide_into_a_folder_another_run_holds_is_one_line(capsys, tmp_path) -> None:
    with RunLock(tmp_path, "guide"):
        code = main(["guide", "--out", str(tmp_path), "--duration", "0.01", "--rerun", "off"])
    err = capsys.readouterr().err
    lines = [line for line in err.splitlines() if line.strip()]
    assert code == 2 and len(lines) == 1, err
    assert "in use by another run" in lines[0] and f"pid={os.getpid()}" in lines[0]
    assert not (tmp_path / "recording.csv").exists()


# --- the recording survives a signal and a full disk --------------------------------------

import errno  # noqa: E402
import json  # noqa: E402
import signal  # noqa: E402

from hgcli import recording  # noqa: E402
from hgcli.errors import RecordingError  # noqa: E402
from hgcli.recording import COLUMNS, RecordingWriter, read_recording  # noqa: E402

ROWS = np.arange(600 * len(COLUMNS), dtype=float).reshape(600, len(COLUMNS))


def write_all(path, rows, block=250):
    """Write ``rows``; a KeyboardInterrupt stops the writing, the writer is closed as a run
    that is interrupted closes its sinks. Returns whether it was interrupted."""
    interrupted = False
    w = RecordingWriter(path, {}, block=block)
    try:
        for row in rows:
            w.write(row)
    except KeyboardInterrupt:
        interrupted = True
    finally:
        w.close()
    return interrupted


def assert_rows_once(path, expected) -> None:
    rec = read_recording(path)  # warnings are errors: a torn line would fail here
    np.testing.assert_array_equal(rec.data, expected)


def test_a_signal_during_a_block_write_is_taken_after_it(tmp_path, monkeypatch) -> None:
    """SIGINT arrives while the second block is being written: the block is written once,
    the interrupt ends the writing after it, close() writes nothing twice."""
    calls = []

    def write_then_signal(fd, data):
        n = os_write(fd, data)
        calls.append(n)
        if len(calls) == 3:  # header, block 1, block 2
            signal.raise_signal(signal.SIGINT)
        return n

    os_write = os.write
    monkeypatch.setattr(recording, "_write", write_then_signal)
    assert write_all(tmp_path / "r.csv", ROWS)
    assert_rows_once(tmp_path / "r.csv", ROWS[:500])


def test_an_interrupt_that_tears_a_block_write_cuts_it_back(tmp_path, monkeypatch) -> None:
    """The write of a block stops half-way with a KeyboardInterrupt: the half line is cut
    back and close() writes the block once, whole."""
    calls = []

    def half_then_interrupt(fd, data):
        calls.append(len(data))
        if len(calls) == 2:
            os.write(fd, data[: len(data) // 2])
            raise KeyboardInterrupt
        return os.write(fd, data)

    monkeypatch.setattr(recording, "_write", half_then_interrupt)
    assert write_all(tmp_path / "r.csv", ROWS)
    assert_rows_once(tmp_path / "r.csv", ROWS[:250])


def full_disk_after(blocks: int):
    calls = []

    def write(fd, data):
        calls.append(len(data))
        if len(calls) > 1 + blocks:  # the header, then ``blocks`` blocks fit
            os.write(fd, data[: len(data) // 3])
            raise OSError(errno.ENOSPC, os.strerror(errno.ENOSPC))
        return os.write(fd, data)

    return write


def test_a_full_disk_keeps_the_whole_blocks_written_before(tmp_path, monkeypatch) -> None:
    monkeypatch.setattr(recording, "_write", full_disk_after(1))
    w = RecordingWriter(tmp_path / "r.csv", {}, block=250)
    with pytest.raises(RecordingError, match="No space left on device"):
        for row in ROWS:
            w.write(row)
    w.close()  # nothing more, no error
    assert_rows_once(tmp_path / "r.csv", ROWS[:250])


def test_a_full_disk_holds_the_robot_and_ends_the_run_with_the_reason(
    tool, guide_config, tmp_path, monkeypatch
) -> None:
    from hgcli.sinks import RecordingSink

    monkeypatch.setattr(recording, "_write", full_disk_after(2))
    ctx = PluginContext(tool=tool, period=1e-3)
    robot = MockRobot(MockRobotConfig(), ctx)
    params = session.control_params(guide_config, tool, read_limits())
    kin = session.make_kinematics(tool)
    source = ScriptedWrenchSource(
        ScriptedWrenchConfig(), ctx, lambda s, k: raw_reading(k, params, np.zeros(3)).as_array()
    )
    sink = RecordingSink(tmp_path / "recording.csv", {}, 7)
    with robot, source:
        out = loop.run(robot, source, kin, loop.ControlLaw(kin, params), [sink],
                       should_stop=lambda s: "duration" if s.time >= 2.0 else None)
    sink.close()
    assert not out.ok
    assert out.reason.startswith("recording: ") and "No space left on device" in out.reason
    assert len(robot.holds) == 1
    assert len(read_recording(tmp_path / "recording.csv")) == 500  # two whole blocks


def test_the_lock_creates_the_run_folder_and_refuses_a_file_or_read_only_one(tmp_path) -> None:
    from hgcli.runlock import RunFolderError

    with RunLock(tmp_path / "new" / "run", "guide"):
        assert (tmp_path / "new" / "run" / LOCK_NAME).is_file()
    (tmp_path / "file").write_text("x")
    with pytest.raises(RunFolderError, match="exists and is not a folder"):
        RunLock(tmp_path / "file", "guide").acquire()
    if os.geteuid() != 0:  # root writes anywhere
        ro = tmp_path / "ro"
        ro.mkdir(mode=0o500)
        with pytest.raises(RunFolderError, match="cannot write the run folder"):
            RunLock(ro, "guide").acquire()


# --- taught waypoints are appended to, never replaced -------------------------------------

from hgcli.evaluate.nominal import NominalFileError, load_nominal  # noqa: E402
from hgcli.plugin_api import RobotState  # noqa: E402
from hgcli.teach import TeachSink  # noqa: E402


def teach(kinematics, path, poses: int, t0: float = 0.0) -> list[str]:
    sink = TeachSink(path, name="taught")
    zeros = np.zeros(7)
    for k in range(poses):
        q = HOME + 0.01 * (k + 1)
        state = RobotState(t0 + k, q, zeros, zeros, (), q)
        sink.record(loop.Tick(k, state, kinematics.compute(q), None, None, 0.0, 0.0, q))
    sink.close()
    return sink.names


def test_a_second_run_with_the_same_waypoints_file_appends(kinematics, tmp_path) -> None:
    path = tmp_path / "waypoints.toml"
    assert teach(kinematics, path, 3) == ["wp1", "wp2", "wp3"]
    assert teach(kinematics, path, 2, t0=10.0) == ["wp4", "wp5"]
    nominal = load_nominal(path)
    assert list(nominal.waypoint_names) == ["wp1", "wp2", "wp3", "wp4", "wp5"]
    assert path.read_text().count("kind = ") == 1  # one header


def test_a_run_that_taught_nothing_leaves_a_file_to_append_to(kinematics, tmp_path) -> None:
    path = tmp_path / "waypoints.toml"
    assert teach(kinematics, path, 0) == []
    assert teach(kinematics, path, 1) == ["wp1"]
    assert list(load_nominal(path).waypoint_names) == ["wp1"]


@pytest.mark.parametrize(
    ("text", "expected"),
    [
        ('format_version = 1\nkind = "line"\npoints = [[0, 0, 0], [1, 0, 0]]\n',
         "not a waypoints file"),
        ('format_version = 1\nkind = "waypoints"\n[[waypoints]]\nname = "wp1"\nposit',
         "torn write"),
        ("kind = = 1\n", "not valid TOML"),
    ],
)
def test_a_file_that_is_not_whole_waypoints_is_not_appended_to(
    kinematics, tmp_path, text, expected
) -> None:
    path = tmp_path / "other.toml"
    path.write_text(text)
    with pytest.raises(NominalFileError, match=expected):
        TeachSink(path)
    assert path.read_text() == text  # untouched


# --- --out that is a file, or cannot be written -------------------------------------------


def test_an_out_that_is_a_file_is_one_line(capsys, tmp_path) -> None:
    target = tmp_path / "a-file"
    target.write_text("keep me\n")
    code = main(["guide", "--out", str(target), "--duration", "0.01", "--rerun", "off"])
    err = capsys.readouterr().err
    lines = [line for line in err.splitlines() if line.strip()]
    assert code == 2 and len(lines) == 1 and "Traceback" not in err, err
    assert "exists and is not a folder" in lines[0]
    assert target.read_text() == "keep me\n"


@pytest.mark.skipif(os.geteuid() == 0, reason="root writes into read-only folders")
def test_an_out_in_a_read_only_folder_is_one_line(capsys, tmp_path) -> None:
    ro = tmp_path / "ro"
    ro.mkdir(mode=0o500)
    code = main(["guide", "--out", str(ro / "run"), "--duration", "0.01", "--rerun", "off"])
    err = capsys.readouterr().err
    lines = [line for line in err.splitlines() if line.strip()]
    assert code == 2 and len(lines) == 1 and "cannot create the run folder" in lines[0], err


@pytest.mark.slow
def test_sigterm_during_a_run_leaves_a_whole_recording(tmp_path) -> None:
    """A real `hg guide` on the simulator, SIGTERM while it records: it ends with the robot
    held, and every row of the recording is there once (times strictly increasing)."""
    import time

    out = tmp_path / "run"
    proc = subprocess.Popen(
        [sys.executable, "-m", "hgcli.cli.main", "guide", "--out", str(out), "--rerun", "off",
         "--no-tool-check"],
        stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True,
    )
    try:
        path = out / "recording.csv"
        deadline = time.monotonic() + 120
        while time.monotonic() < deadline and proc.poll() is None:
            if path.exists() and path.stat().st_size > 1_500_000:  # a few blocks written
                break
            time.sleep(0.05)
        assert proc.poll() is None, proc.stderr.read() if proc.stderr else ""
        proc.send_signal(signal.SIGTERM)
        stdout, stderr = proc.communicate(timeout=60)
    finally:
        if proc.poll() is None:
            proc.kill()
    assert "Traceback" not in stderr, stderr
    assert "terminated" in stdout + stderr
    rec = read_recording(path)
    assert len(rec) >= 1000
    assert np.all(np.diff(rec.time) > 0)


def test_a_full_disk_while_teaching_keeps_the_file_whole(kinematics, tmp_path, monkeypatch):
    """The third pose does not fit: its half-written block is cut back, the error is a
    RecordingError (the loop holds the robot and ends the run with it), the file keeps two."""
    from hgcli import teach as teach_module

    path = tmp_path / "waypoints.toml"
    calls = []

    def write(fd, data):
        calls.append(len(data))
        if len(calls) == 3:
            os.write(fd, data[: len(data) // 2])
            raise OSError(errno.ENOSPC, os.strerror(errno.ENOSPC))
        return os.write(fd, data)

    monkeypatch.setattr(teach_module, "_write", write)
    with pytest.raises(RecordingError, match="waypoints .*No space left on device"):
        teach(kinematics, path, 3)
    assert list(load_nominal(path).waypoint_names) == ["wp1", "wp2"]


# --- the end-of-run files on a full disk ----------------------------------------------------


def _guide_on_a_full_disk(capsys, run) -> tuple[int, list[str], str]:  # noqa: ANN001
    code = main(["guide", "--out", str(run), "--duration", "0.05", "--rerun", "off"])
    out, err = capsys.readouterr()
    return code, [line for line in out.splitlines() if line.startswith("ended: ")], err


def test_summary_json_on_a_full_disk_is_one_line_and_keeps_the_recording(
    capsys, tmp_path, monkeypatch
) -> None:
    from pathlib import Path

    write_text = Path.write_text

    def full(path, text, *args, **kwargs):  # noqa: ANN001, ANN002, ANN003, ANN202
        if not path.name.startswith("summary.json"):
            return write_text(path, text, *args, **kwargs)
        write_text(path, text[: len(text) // 3], *args, **kwargs)  # torn part-way
        raise OSError(errno.ENOSPC, os.strerror(errno.ENOSPC), str(path))

    monkeypatch.setattr(Path, "write_text", full)
    run = tmp_path / "run"
    code, ended, err = _guide_on_a_full_disk(capsys, run)
    assert code == 1 and "Traceback" not in err, err
    assert ended == [
        f"ended: duration 0.05 s reached; {run / 'summary.json'}: cannot write: "
        "No space left on device"
    ]
    assert not (run / "summary.json").exists() and not (run / "summary.json.tmp").exists()
    assert len(read_recording(run / "recording.csv")) >= 40  # whole, as written


def test_a_full_disk_at_the_last_flush_ends_the_run_with_the_reason(
    capsys, tmp_path, monkeypatch
) -> None:
    monkeypatch.setattr(recording, "_write", full_disk_after(0))  # the header only fits
    run = tmp_path / "run"
    code, ended, err = _guide_on_a_full_disk(capsys, run)
    assert code == 1 and "Traceback" not in err, err
    assert len(ended) == 1 and ended[0].startswith("ended: duration 0.05 s reached; recording: ")
    assert ended[0].endswith("cannot write: No space left on device")
    summary = json.loads((run / "summary.json").read_text(encoding="utf-8"))
    assert summary["ok"] is False and summary["reason"] == ended[0].removeprefix("ended: ")
    assert len(read_recording(run / "recording.csv")) == 0  # cut back to the header, whole
