"""Ending an FRI session as the controller expects, against the simulated controller.

When the client decides to stop (close, the loop's hold after Ctrl-C or a watchdog, a refused
target), the commanded motion comes to rest at a bounded deceleration, the client keeps
answering and asks the application (a shared boolean output) to end the overlay; the
controller must see no unanswered commanding message and a commanded speed of zero when it
leaves COMMANDING_ACTIVE. Between overlays the client keeps answering, so a second overlay of
the same session is commanded too.

The controller runs in lockstep (it waits for each answer before the next cycle), so that the
counts do not depend on this computer's scheduling.
"""

from __future__ import annotations

import time
from pathlib import Path

import numpy as np
import pytest
from fri_link import free_udp_port, hold_loop, link, sim_config
from hg_fri_sim.controller_sim import ControllerSim
from hg_fri_sim.sim_backend import KinematicBackend
from hg_iiwa.driver import IiwaDriver
from hg_iiwa.messages import SessionState

from hgcli import session
from hgcli.api import DriverError, PluginContext, RobotState, SessionEndedError, ToolConfig
from hgcli.cli.common import default_guide_config
from hgcli.guiding import GuideRequest, run_guide

PERIOD = 0.005
DECEL = 100.0  # [deg/s^2], the driver's default stop_deceleration_deg_s2
LOCK = {"lockstep": True, "lockstep_timeout_s": 1.0}
ASKED = "the client asked to end the overlay"


class Recorder(KinematicBackend):
    """The ideal servo, recording the target of every COMMANDING_ACTIVE cycle [rad]; its
    external torques follow ``schedule``: (commanding cycle, torques [N m]) from then on."""

    def __init__(self, schedule: list[tuple[int, np.ndarray]] | None = None) -> None:
        super().__init__()
        self.targets: list[np.ndarray] = []
        self.schedule = dict(schedule or [])

    def step(self, q_target: np.ndarray | None):  # type: ignore[no-untyped-def]
        if q_target is not None:
            self.targets.append(np.array(q_target, dtype=float))
            if len(self.targets) in self.schedule:
                self._tau = np.asarray(self.schedule[len(self.targets)], dtype=float)
        return super().step(q_target)


def accelerate(drv: IiwaDriver, ticks: int, speed_deg_s: float = 8.0,
               ramp_ticks: int = 40) -> np.ndarray:
    """Command A1 from rest up to ``speed_deg_s`` (40 deg/s^2) and on; the last target [rad]."""
    v = 0.0
    q = None
    for i in range(ticks):
        s = drv.read()
        if q is None:
            q = s.q_commanded.copy()
        v = np.deg2rad(speed_deg_s) * min(1.0, (i + 1) / ramp_ticks)
        q = q.copy()
        q[0] += v * PERIOD
        drv.command(q)
    assert q is not None
    return q


def joint_speeds_deg_s(targets: list[np.ndarray]) -> np.ndarray:
    """A1's commanded speed per cycle [deg/s] from the applied targets."""
    return np.degrees(np.diff(np.array(targets)[:, 0])) / PERIOD


def check_the_stop(sim: ControllerSim, rec: Recorder, from_cycle: int) -> np.ndarray:
    """What every stop must show the controller; returns A1's speeds from ``from_cycle``."""
    st = sim.stats
    assert st.unanswered_commanding == 0
    assert st.end_speeds_deg_s == [0.0]
    assert st.stop_requests == 1 and st.rejected is None
    assert any(t.reason.startswith(ASKED) for t in st.transitions)
    speeds = joint_speeds_deg_s(rec.targets)[from_cycle:]
    accel = np.abs(np.diff(speeds)) / PERIOD
    assert accel.max() <= DECEL * 1.001  # the ramp, and nothing faster
    assert speeds[-1] == 0.0
    return speeds


def test_closing_while_moving_brings_the_motion_to_rest_and_asks_for_the_end() -> None:
    rec = Recorder()
    with link(sim=LOCK, backend=rec) as (drv, sim):
        accelerate(drv, 80)
        moving_until = len(rec.targets)
        drv.close()
        ended = sim.wait_for(lambda c: c.state is not SessionState.COMMANDING_ACTIVE, 2.0)
        status = drv.status()
    assert ended and drv.ended_cleanly is True
    speeds = check_the_stop(sim, rec, moving_until - 2)
    # the hand computation: 8 deg/s down at 100 deg/s^2 in 5 ms periods
    v0 = 8.0
    n = int(np.ceil(v0 / (DECEL * PERIOD)))
    expected = v0 * (1.0 - np.arange(1, n + 1) / n)
    braking = speeds[speeds < v0 - 1e-9]
    assert np.allclose(braking[:n], expected, atol=1e-6)
    assert status["end"]["overlay_ended"] and status["end"]["braking_periods"] == n
    assert status["ended_cleanly"] is True


def test_a_hold_after_ctrl_c_or_a_watchdog_brakes_from_the_last_target_sent() -> None:
    """The loop's path: read(), then hold(last command) instead of a command, then close()."""
    rec = Recorder()
    with link(sim=LOCK, backend=rec) as (drv, sim):
        last = accelerate(drv, 80)
        moving_until = len(rec.targets)
        drv.read()
        drv.hold(last)
        time.sleep(0.3)  # the keep-alive answers: it brakes, then holds
        assert sim.state is SessionState.COMMANDING_ACTIVE  # nobody asked for the end yet
        drv.close()
        sim.wait_for(lambda c: c.state is not SessionState.COMMANDING_ACTIVE, 2.0)
    assert drv.ended_cleanly is True
    speeds = check_the_stop(sim, rec, moving_until - 2)
    assert speeds[: int(8.0 / (DECEL * PERIOD))].min() > 0.0  # it braked, it did not stop dead


def test_a_refused_target_brakes_from_the_last_safe_target() -> None:
    rec = Recorder()
    with link(sim=LOCK, backend=rec) as (drv, sim):
        last = accelerate(drv, 80)
        moving_until = len(rec.targets)
        drv.read()
        bad = last.copy()
        bad[1] = np.deg2rad(125.0)
        with pytest.raises(DriverError, match="outside"):
            drv.command(bad)
        time.sleep(0.2)
        drv.close()
        sim.wait_for(lambda c: c.state is not SessionState.COMMANDING_ACTIVE, 2.0)
    assert drv.ended_cleanly is True  # the run failed, the session was left cleanly
    check_the_stop(sim, rec, moving_until - 2)
    assert max(abs(np.degrees(t[1] - last[1])) for t in rec.targets) < 1e-9  # A2 never moved


def test_an_application_that_does_not_watch_the_output_is_left_uncleanly() -> None:
    """Negative control: nobody ends the overlay, the client gives up after end_timeout_s."""
    with link(sim={**LOCK, "stop_output": None}, driver={"end_timeout_s": 0.2}) as (drv, sim):
        accelerate(drv, 60)
        drv.close()
        status = drv.status()
    assert drv.ended_cleanly is False
    assert status["end"]["overlay_ended"] is False and sim.stats.stop_requests == 0


def test_answering_goes_on_between_overlays_and_a_second_overlay_is_commanded() -> None:
    # the second overlay starts 1 s after the first ended: the check below has 0.85 s to spare
    with link(sim={"overlays": 2, "overlay_duration_s": 0.5, "overlay_start_s": 1.0}
              ) as (drv, sim):
        with pytest.raises(SessionEndedError, match="left COMMANDING_ACTIVE for MONITORING_READY"):
            hold_loop(drv, 1000, wiggle=1e-3)
        first = sim.stats.commands
        time.sleep(0.15)  # nobody drives: the keep-alive answers the monitoring messages
        assert sim.state is SessionState.MONITORING_READY
        states = hold_loop(drv, 20, wiggle=1e-3)  # waits for the next overlay, commands it
        assert sim.wait_for(lambda c: c.stats.commands >= first + 20, 2.0)
        status = drv.status()
    path = [f"{t.previous.name}->{t.state.name}" for t in sim.stats.transitions]
    assert path.count("COMMANDING_WAIT->COMMANDING_ACTIVE") == 2
    assert "MONITORING_READY->MONITORING_WAIT" not in path  # the quality held between them
    assert status["overlays"] == 2 and states[0].time > 1.4  # 0.5 s commanded, 1 s between
    assert np.array_equal(states[0].q_commanded, states[-1].q_commanded)


def test_a_normal_end_is_raised_once_and_a_failure_every_time() -> None:
    with link(sim={"overlays": 1, "overlay_duration_s": 0.2}, driver={"start_timeout_s": 0.3}
              ) as (drv, _):
        with pytest.raises(SessionEndedError):
            hold_loop(drv, 1000)
        # the next read waits for another overlay; none comes within start_timeout_s
        with pytest.raises(DriverError, match="no FRI overlay started within 0.3 s"):
            drv.read()
        with pytest.raises(DriverError, match="no FRI overlay started"):
            drv.read()


# ---- hg guide: the loop's three ends, against the simulated controller --------------------

def push_torques(push_n: float = 10.0) -> np.ndarray:
    """External joint torques of a hand pushing the TCP along base +y at the start pose, for
    a tool of negligible weight: tau = J_tcp^T [0, push, 0, 0, 0, 0] [N m]."""
    tool = session.load_tool("default")
    start = np.deg2rad([0.0, 30.0, 0.0, -90.0, 0.0, 60.0, 0.0])
    kin = session.make_kinematics(tool).compute(start)
    return kin.J_base_tcp.T @ np.array([0.0, push_n, 0.0, 0.0, 0.0, 0.0])


LIGHT = ToolConfig(mass=0.01, com=[0.0, 0.0, 0.0])


def guide(tmp: Path, sim: ControllerSim, port: int, **over: object) -> dict:
    overrides = dict(over.pop("guide", {}))  # type: ignore[call-overload]
    cfg = session.load_guide_config(default_guide_config("joint-torque"),
                                    {"rate_hz": 1.0 / PERIOD, **overrides})
    req = GuideRequest(robot="iiwa", wrench="joint-torque", tool=LIGHT, guide=cfg, out=tmp,
                       robot_options={"controller_port": sim.address[1], "client_port": port,
                                      "client_host": "127.0.0.1", "receive_timeout_s": 1.0},
                       **over)  # type: ignore[arg-type]
    return run_guide(req)


def pushed_sim(port: int, **cfg: object) -> tuple[ControllerSim, Recorder]:
    """Hands off for 0.5 s of commanding (a check of the tool at rest passes), then a 10 N push
    along base y, 20 N after 1.5 s (the watchdog's 15 N trips)."""
    rec = Recorder([(1, np.zeros(7)), (100, push_torques(10.0)), (300, push_torques(20.0))])
    sim = ControllerSim(sim_config(client_port=port, **{**LOCK, **cfg}), rec)
    sim.open()
    return sim, rec


class InterruptAt:
    """A sink that presses Ctrl-C at tick ``n``."""

    def __init__(self, n: int) -> None:
        self.n = n

    def write(self, tick) -> None:  # type: ignore[no-untyped-def]
        if tick.number == self.n:
            raise KeyboardInterrupt

    def close(self) -> None:
        pass


@pytest.mark.parametrize("end", ["duration", "ctrl-c", "watchdog"])
def test_hg_guide_ends_leave_no_unanswered_message_and_zero_speed(tmp_path: Path,
                                                                  end: str) -> None:
    port = free_udp_port()
    sim, rec = pushed_sim(port)
    over: dict = {}
    if end == "duration":
        over["duration"] = 1.5
    elif end == "ctrl-c":
        over["extra_sinks"] = [InterruptAt(500)]  # moving at full speed by then
    else:  # the push grows to 20 N after 1 s, past the collision threshold
        over["guide"] = {"watchdog": {"max_hand_force": 15.0}}
    with sim:
        summary = guide(tmp_path, sim, port, **over)
        sim.wait_for(lambda c: c.state is not SessionState.COMMANDING_ACTIVE, 2.0)
    robot = summary["status"]["robot"]
    assert summary["ok"] is (end != "watchdog")
    assert {"duration": "duration 1.5 s reached", "ctrl-c": "interrupted (Ctrl-C)",
            "watchdog": "collision: hand force"}[end] in summary["reason"]
    speeds = joint_speeds_deg_s(rec.targets)
    assert np.abs(speeds).max() > 1.0  # the robot was moving when the run ended
    st = sim.stats
    assert st.unanswered_commanding == 0 and st.end_speeds_deg_s == [0.0]
    assert st.stop_requests == 1 and summary["status"]["ended_cleanly"]["robot"] is True
    assert robot["late_fraction"] is not None


def test_speeds_at_the_end_without_the_stop_would_not_be_zero(tmp_path: Path) -> None:
    """Negative control of the test above: a client that falls silent at the end (as the
    driver did) leaves unanswered commanding messages and a non-zero speed."""
    port = free_udp_port()
    sim, _ = pushed_sim(port, client_timeout_s=0.5)
    with sim:
        drv = IiwaDriver.from_options(
            {"controller_port": sim.address[1], "client_port": port, "client_host": "127.0.0.1"},
            PluginContext(tool=LIGHT, period=PERIOD))
        drv.open()
        for i in range(100):
            s: RobotState = drv.read()
            drv.command(s.q_commanded + np.deg2rad([0.04 * i, 0, 0, 0, 0, 0, 0]))  # 8 deg/s
        drv._transport.close()  # silent at once, as before the change
        sim.wait_for(lambda c: c.state is not SessionState.COMMANDING_ACTIVE, 15.0)
        drv.close()
    assert sim.stats.unanswered_commanding > 0 and sim.stats.end_speeds_deg_s[0] > 1.0
