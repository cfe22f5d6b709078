"""The `iiwa` driver against the simulated controller over real UDP on 127.0.0.1."""

from __future__ import annotations

import socket
import subprocess
import sys
import time

import numpy as np
import pytest
from fri_link import DRIVER_DEFAULTS, context, hold_loop, link, sim_config, switch_interval
from hg_fri_sim.controller_sim import ControllerSim
from hg_iiwa.codec import Framing, encode_command, encode_monitoring
from hg_iiwa.driver import IiwaDriver
from hg_iiwa.messages import (
    ClientCommandMode,
    Command,
    ControlMode,
    IpoData,
    Monitoring,
    Quality,
    SessionState,
)

from hgcli.api import ConfigError, DriverError, SessionEndedError

EXT = [0.5, -1.0, 1.5, -2.0, 2.5, -3.0, 3.5]


def test_commands_reach_the_controller_and_the_state_comes_back() -> None:
    with link(sim={"external_torque": EXT}) as (drv, sim):
        states = hold_loop(drv, 40, wiggle=1e-3)
        last = drv.last_state()
        status = drv.status()
        sent = states[-1].q_commanded.copy()
        sent[0] += 1e-3 * np.sin(39 / 10.0)
        # the last target is in (the keep-alive's answers before the first read count as
        # commands too, so their number does not say so)
        assert sim.wait_for(lambda c: np.allclose(c.last_target, sent, rtol=0.0, atol=1e-12),
                            5.0)
        target = sim.last_target
    hold = states[0].q_commanded
    for s in states:
        assert np.array_equal(s.q_commanded, hold)  # the ipo position stays at the hold
        assert np.allclose(s.tau_external, EXT) and np.allclose(s.tau_measured, EXT)
    # the kinematic servo reports the previous target as the measured position
    assert abs(states[-1].q[0] - hold[0]) <= 1.1e-3 and np.allclose(states[-1].q[1:], hold[1:])
    assert np.isclose(target[0], hold[0] + 1e-3 * np.sin(39 / 10.0))
    times = [s.time for s in states]
    assert times[0] == 0.0 and all(b > a for a, b in zip(times, times[1:], strict=False))
    assert last is states[-1]
    assert status["commands"] >= 40 and status["framing"] == "raw"
    assert status["transitions"][:4] == [
        "IDLE->MONITORING_WAIT", "MONITORING_WAIT->MONITORING_READY",
        "MONITORING_READY->COMMANDING_WAIT", "COMMANDING_WAIT->COMMANDING_ACTIVE"]
    assert status["answer_latency_us"]["count"] >= 40
    assert sim.stats.echoes >= 1 and sim.stats.commands >= 40 and sim.stats.rejected is None


@pytest.mark.parametrize(("sim_sign", "driver_sign", "expected"),
                         [(1, 1, 1.0), (-1, 1, -1.0), (-1, -1, 1.0)])
def test_torque_sign(sim_sign: int, driver_sign: int, expected: float) -> None:
    with link(sim={"external_torque": EXT, "torque_sign": sim_sign},
              driver={"torque_sign": driver_sign}) as (drv, _):
        s = hold_loop(drv, 2)[-1]
    assert np.allclose(s.tau_external, expected * np.asarray(EXT))


@pytest.mark.parametrize("multiplier", [1, 3])
def test_receive_multiplier(multiplier: int) -> None:
    with link(sim={"send_period_ms": 2, "receive_multiplier": multiplier}) as (drv, sim):
        states = hold_loop(drv, 30)
        st = drv.status()
        assert sim.wait_for(lambda c: c.stats.commands >= 30, 2.0)
    assert st["receive_multiplier"] == multiplier
    answered = st["answered"]
    # every multiplier-th accepted message is answered, superseded ones too (the last may
    # still be waiting)
    assert abs(st["received"] - multiplier * answered) <= multiplier
    steps = np.diff([s.time for s in states])
    assert np.median(steps) == pytest.approx(0.002 * multiplier, rel=1e-6)


@pytest.mark.parametrize(("version", "framing"), [("1.16", "raw"), ("2.5", "raw"),
                                                  ("2.7", "length-crc32")])
@pytest.mark.parametrize("configured", [False, True])
def test_both_framings(version: str, framing: str, configured: bool) -> None:
    driver = {"fri_version": version} if configured else {}
    with link(sim={"fri_version": version}, driver=driver) as (drv, sim):
        hold_loop(drv, 5)
        assert drv.status()["framing"] == framing
        assert sim.wait_for(lambda c: c.stats.commands >= 5, 2.0) and not sim.stats.invalid


@pytest.mark.parametrize(("sim_version", "driver_version"), [("2.7", "1.16"), ("1.16", "2.7")])
def test_framing_mismatch_is_one_clear_line(sim_version: str, driver_version: str) -> None:
    with link(sim={"fri_version": sim_version}, opened=False,
              driver={"fri_version": driver_version, "connect_timeout_s": 0.3}) as (drv, sim):
        with pytest.raises(DriverError) as err:
            drv.open()
    text = str(err.value)
    assert "could not be decoded" in text and "fri_version" in text and "\n" not in text
    assert sim.stats.received == 0


def _monitoring(seq: int, state: SessionState) -> Monitoring:
    q = np.zeros(7)
    return Monitoring(sequence=seq, reflected_sequence=0, session_state=state,
                      quality=Quality.EXCELLENT, q_measured=q, tau_measured=q, tau_external=q,
                      ipo=IpoData(q, ClientCommandMode.POSITION))


def test_a_datagram_from_another_port_is_ignored() -> None:
    with link() as (drv, sim):
        hold_loop(drv, 3)
        rogue = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
        rogue.bind(("127.0.0.1", 0))
        rogue.settimeout(0.2)
        try:
            data = encode_monitoring(_monitoring(10**6, SessionState.COMMANDING_ACTIVE),
                                     Framing.RAW)
            for _ in range(3):
                rogue.sendto(data, sim.client)
            hold_loop(drv, 5)
            with pytest.raises(TimeoutError):
                rogue.recvfrom(2048)  # never answered
        finally:
            rogue.close()
        assert drv.status()["dropped"]["foreign"] == 3


def test_a_replayed_old_monitoring_message_is_never_taken_as_the_current_state() -> None:
    """A datagram from the controller's address with a counter more than the window behind
    the live one (an old message sent again) is rejected and counted, never returned."""
    with link() as (drv, sim):
        s = hold_loop(drv, 5)[-1]
        live = drv.status()["received"]
        forged_q = s.q + np.deg2rad(5.0)
        forged = Monitoring(sequence=(live - 2000) % 2**32, reflected_sequence=0,
                            session_state=SessionState.COMMANDING_ACTIVE,
                            quality=Quality.EXCELLENT, send_period_ms=5, receive_multiplier=1,
                            control_mode=ControlMode.POSITION_CONTROLMODE, q_measured=forged_q,
                            tau_measured=np.zeros(7), tau_external=np.zeros(7),
                            ipo=IpoData(s.q_commanded, ClientCommandMode.POSITION))
        for _ in range(3):
            sim.inject(encode_monitoring(forged, Framing.RAW))
        states = hold_loop(drv, 30)
        st = drv.status()
    assert st["dropped"]["replayed"] == 3 and st["ended"] is None
    assert not any(np.allclose(x.q, forged_q) for x in states)
    assert max(np.abs(x.q - s.q).max() for x in states) < 1e-9  # the kinematic servo held


def test_random_truncated_oversized_and_foreign_datagrams_are_counted() -> None:
    rng = np.random.default_rng(3)
    valid = encode_monitoring(_monitoring(10**6, SessionState.COMMANDING_ACTIVE), Framing.RAW)
    junk = [
        *(rng.bytes(int(n)) for n in rng.integers(1, 400, 20)),    # random
        *(valid[:n] for n in range(0, len(valid), 7)),               # truncated
        b"\x0a" + bytes(1999),                                       # oversized
        encode_command(Command(1, 1, q=np.zeros(7)), Framing.RAW),   # the other direction
        b"GET / HTTP/1.1\r\n\r\n",                                   # foreign protocol
    ]
    with link() as (drv, sim):
        hold_loop(drv, 5)
        for datagram in junk:
            sim.inject(datagram)
        hold_loop(drv, 40)  # keeps commanding through it
        st = drv.status()
    dropped = st["dropped"]
    assert sum(v for k, v in dropped.items() if k not in ("foreign", "stale")) == len(junk)
    assert dropped.get("oversized") == 1 and dropped.get("identifier", 0) >= 1
    assert dropped.get("incomplete", 0) >= 1 and dropped.get("malformed", 0) >= 1
    assert st["ended"] is None and sim.stats.rejected is None


def test_five_percent_loss_at_5ms_is_survived_with_continuous_commands() -> None:
    # the default quality policy, but late only 50 ms after a message: the losses are judged,
    # not this computer's scheduling
    with link(sim={"send_period_ms": 5, "loss": 0.05, "answer_loss": 0.05, "seed": 11,
                   "quality": {"late_ms": 50.0}}) as (drv, sim):
        hold_loop(drv, 400, wiggle=1e-3)
        st = sim.stats
        aborted = [t for t in st.transitions if "aborted" in t.reason]
    assert not aborted and drv.status()["ended"] is None
    assert st.lost_out > 0 and st.lost_in > 0
    assert st.min_quality_commanding >= Quality.GOOD


def test_overlay_ended_by_the_controller_stops_the_driver() -> None:
    with link() as (drv, sim):
        hold_loop(drv, 10)
        sim.end_overlay()
        with pytest.raises(DriverError, match="left COMMANDING_ACTIVE for MONITORING_READY"):
            hold_loop(drv, 100)
        with pytest.raises(DriverError):
            drv.command(np.zeros(7))  # stays stopped


def test_quality_drop_stops_the_driver() -> None:
    with link() as (drv, sim):
        hold_loop(drv, 10)
        sim.force_quality(Quality.FAIR, cycles=3)
        # the controller aborts in the same message that reports the low quality
        with pytest.raises(DriverError, match=r"left COMMANDING_ACTIVE for MONITORING_WAIT "
                                              r"\(quality FAIR\)"):
            hold_loop(drv, 100)
        n = sim.stats.commands
        sim.wait_for(lambda s: s.state is SessionState.MONITORING_WAIT, 2.0)
    assert sim.stats.commands == n  # nothing was sent after the stop


def test_silence_stops_the_driver_after_the_timeout() -> None:
    with link(driver={"receive_timeout_s": 0.2}) as (drv, sim):
        hold_loop(drv, 5)
        sim.stop()
        with pytest.raises(DriverError, match=r"no FRI datagram from 127\.0\.0\.1:\d+ for 0\.2 s "
                                              r"\(controller was in COMMANDING_ACTIVE\)"):
            hold_loop(drv, 100)


def test_command_outside_a_joint_range_is_not_sent() -> None:
    with link() as (drv, sim):
        s = hold_loop(drv, 5)[-1]
        before = sim.stats.commands
        bad = s.q_commanded.copy()
        bad[1] = np.deg2rad(125.0)
        drv.read()
        with pytest.raises(DriverError, match=r"A2 = 125\.00 deg is outside \[-119\.0, 119\.0\]"):
            drv.command(bad)
        sim.wait_for(lambda x: x.stats.commands > before, 1.0)
        assert np.allclose(sim.last_target, s.q_commanded)  # it got the previous target


def test_command_faster_than_a_joint_speed_limit_is_not_sent() -> None:
    with link() as (drv, sim):
        s = hold_loop(drv, 5)[-1]
        fast = s.q_commanded.copy()
        fast[0] += 0.02  # 0.02 rad in 5 ms = 229 deg/s > 98 deg/s
        drv.read()
        with pytest.raises(DriverError, match=r"A1 moves 1\.146 deg in 5 ms: 229 deg/s > 98"):
            drv.command(fast)
        assert np.allclose(sim.last_target, s.q_commanded)
        assert sim.stats.rejected is None


@pytest.mark.parametrize(("sim", "text"), [
    ({"client_command_mode": "torque"}, "client command mode TORQUE"),
    ({"client_command_mode": "wrench"}, "client command mode WRENCH"),
    ({"client_command_mode": "none"}, "client command mode NO_COMMAND_MODE"),
    ({"control_mode": "joint-impedance"}, "JOINT_IMPEDANCE_CONTROLMODE"),
    ({"overlay_type": "cartesian"}, "CARTESIAN overlay"),
    ({"send_period_ms": 10}, "command period 10 ms"),
])
def test_a_controller_in_the_wrong_mode_is_never_commanded(sim: dict, text: str) -> None:
    with link(sim=sim, period_s=0.005) as (drv, controller):
        with pytest.raises(DriverError) as err:
            drv.read()
        assert text in str(err.value) and "\n" not in str(err.value)
        controller.wait_for(lambda c: c.state is not SessionState.COMMANDING_WAIT, 3.0)
        st = controller.stats
    assert st.echoes == 0 and st.commands == 0 and st.active_cycles == 0


def test_hold_keeps_the_overlay_alive_while_the_caller_is_busy() -> None:
    """The caller computes in Python and lets other threads in every 0.5 ms (its choice: the
    driver leaves the interpreter's switch interval alone)."""
    with link() as (drv, sim), switch_interval(0.0005):
        s = hold_loop(drv, 5)[-1]
        drv.read()
        drv.hold(s.q_commanded)
        n = sim.stats.commands
        busy_until = time.perf_counter() + 0.5
        while time.perf_counter() < busy_until:  # pure Python: the caller holds the GIL
            sum(i * i for i in range(2000))
        kept = sim.stats.commands - n
        hold_loop(drv, 5)  # and commanding goes on
        assert np.allclose(sim.last_target, s.q_commanded)
        aborted = [t for t in sim.stats.transitions if "aborted" in t.reason]
    assert kept > 0  # the keep-alive answered while the caller was busy
    assert not aborted and sim.stats.min_quality_commanding >= Quality.GOOD


def test_the_overlay_ending_during_a_hold_stops_the_driver() -> None:
    with link() as (drv, sim):
        s = hold_loop(drv, 5)[-1]
        drv.hold(s.q_commanded)
        sim.end_overlay()
        sim.wait_for(lambda c: c.state is SessionState.MONITORING_READY, 2.0)
        time.sleep(0.05)
        with pytest.raises(DriverError, match="left COMMANDING_ACTIVE for MONITORING_READY"):
            drv.read()


def test_no_overlay_within_the_start_timeout() -> None:
    with link(sim={"overlay_start_s": None}, driver={"start_timeout_s": 0.3}) as (drv, _):
        with pytest.raises(DriverError, match="no FRI overlay started within 0.3 s "
                                              r"\(controller in MONITORING_READY\)"):
            drv.read()


# ---- bad input: one line, nothing commanded ---------------------------------------------------

def test_nobody_sending_is_one_clear_line() -> None:
    silent = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
    silent.bind(("127.0.0.1", 0))
    try:
        drv = IiwaDriver.from_options({**DRIVER_DEFAULTS, "connect_timeout_s": 0.3,
                                       "controller_port": silent.getsockname()[1]},
                                      context(0.005))
        with pytest.raises(DriverError) as err:
            drv.open()
    finally:
        silent.close()
    text = str(err.value)
    assert text.startswith("no FRI datagram from 127.0.0.1:") and "for 0.3 s" in text
    assert "is the Sunrise application running" in text and "\n" not in text
    assert not drv.is_open


def test_wrong_controller_host_names_the_sender_it_ignored() -> None:
    with link(driver={"controller_host": "127.0.0.2", "connect_timeout_s": 0.5},
              opened=False) as (drv, sim):
        with pytest.raises(DriverError) as err:
            drv.open()
    text = str(err.value)
    assert "no FRI datagram from 127.0.0.2:" in text
    assert "from other senders, last 127.0.0.1:" in text and "check controller_host" in text
    assert sim.stats.received == 0


def test_port_in_use_is_one_clear_line() -> None:
    taken = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
    taken.bind(("127.0.0.1", 0))
    try:
        port = taken.getsockname()[1]
        drv = IiwaDriver.from_options({**DRIVER_DEFAULTS, "client_port": port}, context(0.005))
        with pytest.raises(DriverError, match=rf"cannot bind UDP 127\.0\.0\.1:{port} for FRI: "
                                              r"port in use"):
            drv.open()
    finally:
        taken.close()


def test_simulator_port_in_use_is_one_clear_line() -> None:
    taken = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
    taken.bind(("127.0.0.1", 0))
    try:
        sim = ControllerSim(sim_config(port=taken.getsockname()[1]))
        with pytest.raises(Exception, match="port in use"):
            sim.open()
    finally:
        taken.close()


@pytest.mark.parametrize(("options", "field"), [
    ({"controller_host": "robot.local"}, "controller_host"),
    ({"controller_port": 70000}, "controller_port"),
    ({"fri_version": "3.1"}, "fri_version"),
    ({"torque_sign": 2}, "torque_sign"),
    ({"receive_timeout": 1}, "receive_timeout"),
])
def test_bad_options_are_one_line_naming_the_field(options: dict, field: str) -> None:
    with pytest.raises(ConfigError) as err:
        IiwaDriver.from_options(options, context(0.001))
    assert field in str(err.value) and "\n" not in str(err.value)


def test_the_driver_and_the_controller_sim_import_no_mujoco() -> None:
    code = ("import sys, hg_iiwa.driver, hg_fri_sim.controller_sim, hg_fri_sim.sim_mujoco, "
            "hg_fri_sim.command; sys.exit(1 if 'mujoco' in sys.modules else 0)")
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True)
    assert out.returncode == 0, out.stdout + out.stderr


def test_the_fri_sim_command_module_imports_only_typer_and_the_standard_library() -> None:
    heavy = ("numpy", "pydantic", "hgcli", "hg_iiwa", "hg_fri_sim.controller_sim")
    code = ("import sys, hg_fri_sim.command; "
            f"print([m for m in {heavy!r} if m in sys.modules])")
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True)
    assert out.returncode == 0, out.stderr
    assert out.stdout.strip() == "[]"
    control = subprocess.run([sys.executable, "-c", code.replace(
        "hg_fri_sim.command;", "hg_fri_sim.command, hg_fri_sim.controller_sim;")],
        capture_output=True, text=True)
    assert "numpy" in control.stdout  # negative control: the check sees a heavy import


def test_ended_cleanly_after_close_says_whether_the_overlay_was_left_as_the_controller_expects(
) -> None:
    with link() as (normal, sim):  # the controller ends the overlay with good quality
        hold_loop(normal, 5)
        sim.end_overlay()
        with pytest.raises(SessionEndedError):
            hold_loop(normal, 100)
        assert normal.ended_cleanly is None  # still open
        normal.close()
    with link() as (closed, _):  # closed while the overlay runs: brought to rest, then ended
        hold_loop(closed, 5)
        closed.close()
    with link() as (refused, _):  # stopped on a target beyond a range, then closed
        s = hold_loop(refused, 5)[-1]
        bad = s.q_commanded.copy()
        bad[1] = np.deg2rad(125.0)
        refused.read()
        with pytest.raises(DriverError):
            refused.command(bad)
        refused.close()
    with link(sim={"overlay_start_s": None}) as (monitoring, _):  # never commanded
        monitoring.close()
    with link() as (dropped, sim):  # the controller aborted the overlay: answers missing
        hold_loop(dropped, 5)
        sim.force_quality(Quality.POOR, cycles=3)
        with pytest.raises(DriverError, match="quality POOR"):
            hold_loop(dropped, 100)
        dropped.close()
    with link(sim={"stop_output": None}, driver={"end_timeout_s": 0.1}) as (ignored, _):
        hold_loop(ignored, 5)  # an application that never ends the overlay
        ignored.close()
    assert normal.ended_cleanly is True and monitoring.ended_cleanly is True
    assert closed.ended_cleanly is True and refused.ended_cleanly is True
    assert dropped.ended_cleanly is False and ignored.ended_cleanly is False
