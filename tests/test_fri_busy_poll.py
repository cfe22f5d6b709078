"""The FRI socket's busy poll (`busy_poll_us`): around the next datagram's expected arrival the
receive asks the socket without sleeping; before that window it waits in the kernel, after it
too, and a timeout is a timeout as without it."""

from __future__ import annotations

import socket
import time
from collections.abc import Iterator

import pytest
from fri_link import context, hold_loop, link
from hg_iiwa import transport
from hg_iiwa.driver import IiwaDriver
from hg_iiwa.transport import UdpTransport

from hgcli.api import ConfigError


@pytest.fixture
def pair() -> Iterator[tuple[UdpTransport, socket.socket]]:
    """A transport bound on loopback and the peer socket that sends to it."""
    peer = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
    peer.bind(("127.0.0.1", 0))
    t = UdpTransport("127.0.0.1", 0, "127.0.0.1", peer.getsockname()[1])
    t.open()
    yield t, peer
    t.close()
    peer.close()


class Calls:
    """What the transport asks of the kernel, in order: ("select", timeout) and ("recv",
    the socket's timeout at the call: 0.0 non-blocking, > 0 a timed wait)."""

    def __init__(self, monkeypatch: pytest.MonkeyPatch) -> None:
        self.log: list[tuple[str, float]] = []
        real_recv, real_select = transport.receive_stamped, transport._select

        def recv(sock: socket.socket, buf: bytearray, stamped: bool):  # noqa: ANN202
            self.log.append(("recv", sock.gettimeout()))
            return real_recv(sock, buf, stamped)

        def select(r, w, x, timeout):  # noqa: ANN001, ANN202
            self.log.append(("select", timeout))
            return real_select(r, w, x, timeout)

        monkeypatch.setattr(transport, "receive_stamped", recv)
        monkeypatch.setattr(transport, "_select", select)

    def kinds(self) -> list[str]:
        return [k if k == "select" else ("spin" if t == 0.0 else "wait") for k, t in self.log]


def _first_datagram(t: UdpTransport, peer: socket.socket) -> None:
    peer.sendto(b"first", t.address)
    assert t.receive(1.0).data == b"first"  # the transport now knows when the next is due


def test_inside_the_window_a_queued_datagram_is_taken_without_a_wait(
    pair: tuple[UdpTransport, socket.socket], monkeypatch: pytest.MonkeyPatch
) -> None:
    t, peer = pair
    _first_datagram(t, peer)
    t.busy_poll_s, t.period_s = 0.08, 0.2  # due 200 ms after the first: window 120-280 ms
    calls = Calls(monkeypatch)
    peer.sendto(b"second", t.address)
    time.sleep(0.15)  # queued, and the window open
    assert t.receive(1.0).data == b"second"
    assert calls.kinds() == ["spin"]
    # negative control: without the busy poll the same receive is a timed wait in the kernel
    t.busy_poll_s = 0.0
    calls.log.clear()
    peer.sendto(b"third", t.address)
    time.sleep(0.002)
    assert t.receive(1.0).data == b"third"
    assert calls.kinds() == ["wait"]


@pytest.mark.parametrize("asked", [0.04, 1.0], ids=["40 ms", "1 s, capped at 40 ms"])
def test_it_sleeps_until_the_window_spins_through_it_then_waits_out_the_timeout(
    pair: tuple[UdpTransport, socket.socket], monkeypatch: pytest.MonkeyPatch, asked: float
) -> None:
    """Due 100 ms after the first datagram, the window is 60-140 ms: 40 ms either side, as
    asked or as capped (at most 40 % of the period), wide enough that a loaded machine does
    not sleep through it."""
    t, peer = pair
    _first_datagram(t, peer)
    t.busy_poll_s, t.period_s = asked, 0.1
    calls = Calls(monkeypatch)
    start = time.perf_counter()
    assert t.receive(0.3) is None  # nothing more comes
    elapsed = time.perf_counter() - start
    kinds = calls.kinds()
    assert kinds[0] == "select" and 0.0 < calls.log[0][1] <= 0.06
    assert kinds.count("spin") > 10  # it asked again and again inside the window
    assert kinds[-1] == "wait"  # then waited in the kernel again
    assert elapsed >= 0.3  # the timeout holds as without the busy poll


def test_a_datagram_before_the_window_ends_the_sleep(
    pair: tuple[UdpTransport, socket.socket], monkeypatch: pytest.MonkeyPatch
) -> None:
    t, peer = pair
    _first_datagram(t, peer)
    t.busy_poll_s, t.period_s = 0.01, 10.0  # due in 10 s: the window is far away
    calls = Calls(monkeypatch)
    peer.sendto(b"early", t.address)
    start = time.perf_counter()
    assert t.receive(30.0).data == b"early"
    assert time.perf_counter() - start < 5.0  # not slept until the window
    assert calls.kinds() == ["select", "spin"]


def test_a_receive_without_waiting_never_spins(
    pair: tuple[UdpTransport, socket.socket], monkeypatch: pytest.MonkeyPatch
) -> None:
    t, peer = pair
    _first_datagram(t, peer)
    t.busy_poll_s, t.period_s = 0.05, 0.01
    calls = Calls(monkeypatch)
    assert t.receive(0.0) is None  # the drain: only what is queued
    assert calls.kinds() == ["spin"]  # one non-blocking call, no loop


def test_the_driver_spins_as_configured_and_keeps_the_session() -> None:
    with link(driver={"busy_poll_us": 300.0}) as (drv, sim):
        assert drv._transport.busy_poll_s == pytest.approx(3e-4)
        hold_loop(drv, 40)
        assert drv._transport.period_s == pytest.approx(sim.cfg.send_period_ms * 1e-3)
        assert sim.wait_for(lambda c: c.stats.commands >= 40, 2.0)


@pytest.mark.parametrize("value", [-1.0, 1500.0])
def test_a_bad_busy_poll_is_one_line_naming_the_field(value: float) -> None:
    with pytest.raises(ConfigError) as err:
        IiwaDriver.from_options({"busy_poll_us": value}, context(0.001))
    assert "busy_poll_us" in str(err.value) and "\n" not in str(err.value)
