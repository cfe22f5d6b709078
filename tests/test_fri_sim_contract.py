"""The simulated controller against clients that behave like KUKA's example FRI clients.

Each client here is a few lines over a UDP socket and the codec: it answers every message it
reads (the header in the monitoring states, the ipo position in COMMANDING_WAIT, the ipo
position as the target in COMMANDING_ACTIVE), with one behaviour changed per test: it omits
the joint positions, it answers late, it stops answering. A real controller refuses or aborts
each of them; so must the simulator, with the reason in its statistics. The labels it sends
must agree with the session state (MONITORING_WAIT below GOOD, the others at least GOOD).
"""

from __future__ import annotations

import socket
import time
from collections.abc import Callable

import numpy as np
import pytest
from fri_link import ONE_PERIOD_QUALITY, free_udp_port, sim_config
from hg_fri_sim.controller_sim import ControllerSim
from hg_iiwa.codec import Framing, decode_monitoring, encode_command
from hg_iiwa.messages import Command, Monitoring, Quality, SessionState

from hgcli.api import ConfigError, validate

S = SessionState
Answer = Callable[[Monitoring, int], Command | None]


def kuka_like(msg: Monitoring, n: int) -> Command | None:
    """What the SDK's example clients send (``n``: the client's own counter)."""
    q = None
    if msg.session_state.commanding:
        assert msg.ipo is not None
        q = msg.ipo.q_ipo
    return Command(n, msg.sequence, q=q, has_command_data=q is not None)


class Client:
    """A scripted FRI client on loopback.

    Args:
        answer: the command for a message (None: no answer).
        delay_s: every answer leaves this long after its message arrived.
        silent_after_s: no answer at all after this long.
    """

    def __init__(self, answer: Answer = kuka_like, delay_s: float = 0.0,
                 silent_after_s: float | None = None) -> None:
        self.answer = answer
        self.delay_s = delay_s
        self.silent_after_s = silent_after_s
        self.sock = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
        self.sock.bind(("127.0.0.1", free_udp_port()))
        self.sock.setblocking(False)
        self.seen: list[Monitoring] = []

    @property
    def port(self) -> int:
        return int(self.sock.getsockname()[1])

    def run(self, sim: ControllerSim, until: Callable[[ControllerSim], bool],
            timeout_s: float) -> bool:
        """Answer until ``until(sim)`` or ``timeout_s`` [s]; whether ``until`` came true."""
        start = time.perf_counter()
        queue: list[tuple[float, bytes]] = []
        n = 0
        address = sim.address  # once: the simulator closes its socket when it is done
        try:
            while time.perf_counter() - start < timeout_s:
                if until(sim):
                    return True
                now = time.perf_counter()
                for _, data in [x for x in queue if x[0] <= now]:
                    self.sock.sendto(data, address)
                queue = [x for x in queue if x[0] > now]
                try:
                    data, _ = self.sock.recvfrom(2048)
                except BlockingIOError:
                    time.sleep(0.0002)
                    continue
                msg = decode_monitoring(data, Framing.RAW)
                self.seen.append(msg)
                if self.silent_after_s is not None and now - start > self.silent_after_s:
                    continue
                cmd = self.answer(msg, n) if msg.session_state is not S.IDLE else None
                if cmd is not None:
                    n += 1
                    queue.append((now + self.delay_s, encode_command(cmd, Framing.RAW)))
            return until(sim)
        finally:
            self.sock.close()


def controller(client: Client, **cfg: object) -> ControllerSim:
    sim = ControllerSim(sim_config(client_port=client.port, **cfg))
    sim.open()
    return sim


def reasons(sim: ControllerSim) -> list[str]:
    return [t.reason for t in sim.stats.transitions]


def not_commanding(sim: ControllerSim) -> bool:
    path = [t.state for t in sim.stats.transitions]
    return S.COMMANDING_ACTIVE in path and not sim.state.commanding


# ---- a client that omits the values its command mode needs ---------------------------------

@pytest.mark.parametrize("where", [S.COMMANDING_WAIT, S.COMMANDING_ACTIVE])
def test_a_commanding_answer_without_joint_positions_ends_the_overlay(where: SessionState
                                                                       ) -> None:
    def omits(msg: Monitoring, n: int) -> Command | None:
        cmd = kuka_like(msg, n)
        if cmd is not None and msg.session_state is where and (
                where is S.COMMANDING_WAIT or n > 40):
            return Command(n, msg.sequence)  # the header only
        return cmd

    client = Client(omits)
    sim = controller(client, overlay_duration_s=2.0)
    with sim:
        ended = client.run(sim, lambda c: c.stats.rejected is not None
                           and not c.state.commanding, 3.0)
    assert ended
    assert "lacks commandData.jointPosition" in sim.stats.rejected
    assert "client command mode POSITION needs" in sim.stats.rejected
    assert any(r.startswith("overlay aborted: the answer to message") for r in reasons(sim))
    if where is S.COMMANDING_WAIT:
        assert sim.stats.commands == 0


@pytest.mark.parametrize(("mode", "field"), [("torque", "jointTorque"),
                                             ("wrench", "cartesianWrenchFeedForward")])
def test_torque_and_wrench_overlays_need_their_values(mode: str, field: str) -> None:
    client = Client()  # joint positions only
    sim = controller(client, client_command_mode=mode)
    with sim:
        client.run(sim, lambda c: c.stats.rejected is not None and not c.state.commanding, 3.0)
    assert f"lacks commandData.{field}" in sim.stats.rejected
    assert S.COMMANDING_ACTIVE not in [t.state for t in sim.stats.transitions]

    def complete(msg: Monitoring, n: int) -> Command | None:
        cmd = kuka_like(msg, n)
        if cmd is None or cmd.q is None:
            return cmd
        extra = {"tau": np.zeros(7)} if mode == "torque" else {"wrench": np.zeros(6)}
        return Command(n, msg.sequence, q=cmd.q, has_command_data=True, **extra)

    client = Client(complete)
    sim = controller(client, client_command_mode=mode)
    with sim:
        reached = client.run(sim, lambda c: c.state is S.COMMANDING_ACTIVE, 3.0)
    assert reached and sim.stats.rejected is None  # with the values, the overlay runs


def test_cartesian_pose_mode_is_refused_cleanly(capsys: pytest.CaptureFixture[str]) -> None:
    from hg_fri_sim.sim_config import ControllerSimConfig

    from hgcli.cli.main import main

    with pytest.raises(ConfigError, match="cartesian-pose.*not simulated"):
        validate(ControllerSimConfig, {"client_command_mode": "cartesian-pose"}, "fri-sim")
    assert main(["fri-sim", "--backend", "kinematic", "--client-command-mode",
                 "cartesian-pose", "--duration", "0.1"]) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and "measuredCartesianPose" in err[0]


# ---- a client that answers late ---------------------------------------------------------------

def test_a_client_that_answers_late_never_gets_an_overlay() -> None:
    client = Client(delay_s=0.008)  # 8 ms after each message, at a 5 ms send period
    sim = controller(client, quality=ONE_PERIOD_QUALITY)
    with sim:
        client.run(sim, lambda c: False, 0.6)
    st = sim.stats
    assert st.late > 50 and st.on_time == 0
    assert [t.state for t in st.transitions] == [S.MONITORING_WAIT]
    assert {m.quality for m in client.seen} <= {Quality.POOR, Quality.FAIR}


def test_a_client_that_becomes_late_loses_the_overlay() -> None:
    def answer(msg: Monitoring, n: int) -> Command | None:
        if n > 60:
            time.sleep(0.007)  # falls behind: every answer later than the period
        return kuka_like(msg, n)

    client = Client(answer)
    sim = controller(client, quality=ONE_PERIOD_QUALITY)
    with sim:
        aborted = client.run(sim, not_commanding, 5.0)
    assert aborted and any(r.startswith("overlay aborted: quality") for r in reasons(sim))
    assert sim.stats.unanswered_commanding > 0 or sim.stats.late > 0


# ---- a client that stops answering ---------------------------------------------------------

@pytest.mark.parametrize("lockstep", [False, True])
def test_a_client_that_stops_answering_is_given_up(lockstep: bool) -> None:
    client = Client(silent_after_s=0.4)
    sim = controller(client, lockstep=lockstep, lockstep_timeout_s=0.5, client_timeout_s=0.5,
                     abort_on_quality=False)  # measure-only: only the timeout can end it
    with sim:
        client.run(sim, lambda c: c.done.is_set(), 4.0)
        sim.wait_for(lambda c: c.done.is_set(), 2.0)
    st = sim.stats
    assert st.ended == "session closed: no answer from the client for 0.5 s"
    assert "overlay aborted: no answer from the client for 0.5 s" in reasons(sim)
    assert st.unanswered_commanding > 0 and st.end_speeds_deg_s == [0.0]


def test_a_client_that_never_answers_is_given_up() -> None:
    client = Client(silent_after_s=0.0)
    sim = controller(client, client_timeout_s=0.3)
    with sim:
        client.run(sim, lambda c: c.done.is_set(), 2.0)
    assert sim.done.is_set() and sim.stats.ended == (
        "session closed: no answer from the client for 0.3 s")
    assert [t.state for t in sim.stats.transitions] == [S.MONITORING_WAIT, S.IDLE]


# ---- quality labels --------------------------------------------------------------------------

def test_quality_labels_agree_with_the_session_state() -> None:
    client = Client()
    sim = controller(client, overlay_duration_s=0.3, close_after_s=0.1)
    with sim:
        client.run(sim, lambda c: c.done.is_set(), 3.0)
    seen = client.seen
    states = {m.session_state for m in seen}
    assert {S.MONITORING_WAIT, S.MONITORING_READY, S.COMMANDING_WAIT, S.COMMANDING_ACTIVE} <= states
    for m in seen:
        if m.session_state is S.MONITORING_WAIT:
            assert m.quality < Quality.GOOD, m
        elif m.session_state is not S.IDLE:
            assert m.quality >= Quality.GOOD, m
    assert sim.stats.unanswered_commanding == 0


def test_measure_only_labels_agree_with_the_session_state_too() -> None:
    client = Client(delay_s=0.006)  # late, but measure-only: the overlay runs
    sim = controller(client, abort_on_quality=False, overlay_start_s=None,
                     quality=ONE_PERIOD_QUALITY)
    with sim:
        client.run(sim, lambda c: False, 0.4)
    assert all(m.quality < Quality.GOOD for m in client.seen
               if m.session_state is S.MONITORING_WAIT)
    assert sim.state is S.MONITORING_WAIT  # it never got good enough to be ready
