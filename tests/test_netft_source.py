"""The `netft` client against the simulated sensor over loopback sockets, with every fault.

Most tests use the `netft-sim` source (the `netft` client reading a simulated sensor it serves
itself), fed each read by a mock robot's flange sensor (no MuJoCo); the values still travel
through the sensor's UDP socket and the client's. The others start a wall-clock simulated
sensor and point the plain `netft` source at it.
"""

from __future__ import annotations

import contextlib
import socket
from collections.abc import Iterator

import numpy as np
import pytest
from hg_netft.calibration import Scale, UnknownUnitError, netftapi2_xml
from hg_netft.codec import Command, Record, Status, encode_record
from hg_netft.http import SensorHttpError
from hg_netft.source import (
    ImplausibleWrenchError,
    NetFTSource,
    NoSensorError,
    StreamStoppedError,
)
from hg_netft.stream import SensorRestartedError, SensorStatusError
from hg_netft_sim.sim import SimSensorConfig, SimulatedSensor
from hg_netft_sim.source import SimulatedNetFTSource

from hgcli import loop, registry, session
from hgcli.config import ToolConfig
from hgcli.core import compensation
from hgcli.core.spatial import Wrench
from hgcli.errors import ConfigError, WrenchSourceError
from hgcli.plugin_api import PluginContext, WrenchSample
from hgcli.robot_model import read_limits
from hgcli.testing import MockRobot, MockRobotConfig

QUIET = {"force_noise": 0.0, "torque_noise": 0.0}
HAND = Wrench(np.array([2.0, -1.5, 4.0]), np.array([0.3, -0.2, 0.1]))


class FlangeRobot(MockRobot):
    """The mock robot with a flange sensor: the resting tool's weight plus ``extra``."""

    name = "flange-mock"

    def __init__(self, context: PluginContext, kinematics, offset=None) -> None:  # type: ignore[no-untyped-def]
        super().__init__(MockRobotConfig(), context)
        self.kinematics = kinematics
        self.tool = context.tool.parameters()
        self.extra = Wrench(np.zeros(3), np.zeros(3))
        self.sensor_offset = offset if offset is not None else np.zeros(6)

    def true_wrench(self) -> Wrench:
        kin = self.kinematics.compute(self.last_state().q)
        g = compensation.tool_gravity_wrench_in_sensor(kin.R_base_sensor, self.tool)
        return Wrench.from_array(g.as_array() + self.extra.as_array() + self.sensor_offset)

    def flange_wrench(self) -> WrenchSample:
        return WrenchSample(self.true_wrench(), self.last_state().time)


@pytest.fixture
def ctx(tool: ToolConfig) -> PluginContext:
    return PluginContext(tool=tool)


@pytest.fixture
def robot(ctx, kinematics) -> Iterator[FlangeRobot]:  # type: ignore[no-untyped-def]
    with FlangeRobot(ctx, kinematics) as r:
        yield r


@contextlib.contextmanager
def embedded(ctx: PluginContext, robot: FlangeRobot, sim: dict | None = None,
             **options) -> Iterator[SimulatedNetFTSource]:
    """`netft-sim`, open and bound to ``robot``: the client and its simulated sensor."""
    src = SimulatedNetFTSource.from_options({"sim": {**QUIET, **(sim or {})}, **options}, ctx)
    with src:
        src.bind(robot)
        yield src


def reads(src: NetFTSource, robot: FlangeRobot, kinematics, n: int) -> list[WrenchSample]:  # type: ignore[no-untyped-def]
    out = []
    for _ in range(n):
        state = robot.read()
        out.append(src.read(state, kinematics.compute(state.q)))
    return out


def read_until_error(src, robot, kinematics, limit: int = 2000):  # type: ignore[no-untyped-def]
    samples: list[WrenchSample] = []
    with pytest.raises(WrenchSourceError) as info:
        for _ in range(limit):
            state = robot.read()
            samples.append(src.read(state, kinematics.compute(state.q)))
    return samples, info.value


def one_line(err: BaseException) -> str:
    msg = str(err)
    assert msg and "\n" not in msg
    return msg


def free_udp_port() -> socket.socket:
    """A bound UDP socket that never answers: nothing else can be at its port."""
    s = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
    s.bind(("127.0.0.1", 0))
    return s


# -- scale and units ------------------------------------------------------------------------------

@pytest.mark.parametrize("scale", [
    {"counts_per_force": 1e6, "counts_per_torque": 1e6, "force_units": "N", "torque_units": "N-m"},
    {"counts_per_force": 1e6, "counts_per_torque": 1e3, "force_units": "N", "torque_units": "N-mm"},
    {"counts_per_force": 1e3, "counts_per_torque": 1e6, "force_units": "kN",
     "torque_units": "kN-m"},
    {"counts_per_force": 1e5, "counts_per_torque": 1e5, "force_units": "lbf",
     "torque_units": "lbf-in"},
    {"counts_per_force": 2.5e4, "counts_per_torque": 800.0, "force_units": "kgf",
     "torque_units": "kgf-cm"},
])
def test_scale_factors_give_newtons_and_newton_metres(ctx, robot, kinematics, scale) -> None:  # type: ignore[no-untyped-def]
    robot.extra = HAND
    with embedded(ctx, robot, scale) as src:
        (sample,) = reads(src, robot, kinematics, 1)
        per_count = src.scale.per_count()  # type: ignore[union-attr]
        assert src.scale.counts_per_torque == scale["counts_per_torque"]  # type: ignore[union-attr]
    expected = robot.true_wrench().as_array()
    assert np.all(np.abs(sample.wrench.as_array() - expected) <= 0.5 * per_count + 1e-12)
    assert np.abs(sample.wrench.torque - expected[3:]).max() < 1e-3  # never 1000x off


def test_config_scale_skips_http(ctx, robot, kinematics) -> None:  # type: ignore[no-untyped-def]
    # The sensor serves N-mm over HTTP; the override says N-m with 1e6: the override wins.
    override = {"counts_per_force": 1e6, "counts_per_torque": 1e6, "force_units": "N",
                "torque_units": "N-m"}
    with embedded(ctx, robot, {"counts_per_torque": 1e6, "faults": {"http_error": 500}},
                  scale=override) as src:
        assert src.sim is not None and src.sim.http_requests == 0
        assert src.status()["scale"]["source"] == "config [scale]"
        reads(src, robot, kinematics, 3)


# -- the newest record ----------------------------------------------------------------------------

def test_drain_uses_the_newest_of_many_queued_records(ctx, robot, kinematics) -> None:  # type: ignore[no-untyped-def]
    with embedded(ctx, robot) as src:
        assert src.sim is not None
        for i in range(50):  # the sensor sends 50 records while the loop is busy
            src.sim.feed(Wrench(np.array([float(i), 0, 0]), np.zeros(3)))
        robot.extra = HAND
        (sample,) = reads(src, robot, kinematics, 1)
        np.testing.assert_allclose(sample.wrench.as_array(), robot.true_wrench().as_array(),
                                   atol=1e-6)
        c = src.status()
        assert c["records"] == 52 and c["dropped"] == 0  # start, 50 queued, this tick's


def test_wall_clock_sensor_faster_than_the_reader_never_lags(ctx, tool, kinematics) -> None:  # type: ignore[no-untyped-def]
    import time

    plain = MockRobot(MockRobotConfig(), ctx)
    with SimulatedSensor(SimSensorConfig(rate_hz=2000.0, **QUIET)) as sensor, plain:
        host, port = sensor.address
        src = NetFTSource.from_options({"host": host, "port": port,
                                        "http_port": sensor.http_port}, ctx)
        with src:
            src.bind(plain)
            for _ in range(5):
                time.sleep(0.03)  # 60 records queue up between reads
                before = sensor.status()["records"]
                state = plain.read()
                src.read(state, kinematics.compute(state.q))
                assert src.last_record is not None and src.last_record.rdt_sequence >= before - 1
        for _ in range(200):  # the sensor's request thread acts within milliseconds
            if not sensor.streaming:
                break
            time.sleep(0.005)
        stops = [r for r, _ in sensor.requests if r.command == Command.STOP]
        assert len(stops) == 1 and not sensor.streaming  # close sent the stop request
        assert src.ended_cleanly


# -- faults that are counted, the run goes on -----------------------------------------------------

@pytest.mark.parametrize("fault, counter", [
    ({"drop": 0.3}, "dropped"), ({"duplicate": 0.5}, "stale"), ({"reorder": 0.4}, "stale"),
    ({"truncate": 0.3}, "truncated"), ({"oversize": 0.3}, "oversized"),
    ({"status": Status.MONITOR_WARNING}, "status_warnings"),
])
def test_counted_faults_keep_the_values_right(ctx, robot, kinematics, fault, counter) -> None:  # type: ignore[no-untyped-def]
    robot.extra = HAND
    with embedded(ctx, robot, {"faults": fault}, max_missed_ticks=50) as src:
        samples = reads(src, robot, kinematics, 300)
        status = src.status()
        used = src.last_record
    assert status[counter] > 10
    expected = robot.true_wrench().as_array()
    for s in samples:  # every sample, fresh or repeated, is a real reading
        np.testing.assert_allclose(s.wrench.as_array(), expected, atol=1e-6)
    assert sum(s.fresh for s in samples) > 100
    assert used is not None and used.rdt_sequence > 150


def test_reordered_records_never_go_back(ctx, robot, kinematics) -> None:  # type: ignore[no-untyped-def]
    with embedded(ctx, robot, {"faults": {"reorder": 0.5, "duplicate": 0.2}},
                  max_missed_ticks=50) as src:
        seqs = []
        for _ in range(300):
            reads(src, robot, kinematics, 1)
            assert src.last_record is not None
            seqs.append(src.last_record.rdt_sequence)
        assert src.status()["stale"] > 10
    assert seqs == sorted(seqs)


def test_datagrams_from_other_addresses_are_ignored(ctx, robot, kinematics) -> None:  # type: ignore[no-untyped-def]
    with embedded(ctx, robot) as src, socket.socket(socket.AF_INET, socket.SOCK_DGRAM) as rogue:
        rogue.bind(("127.0.0.1", 0))
        assert src.local_address is not None
        target = ("127.0.0.1", src.local_address[1])
        for i in range(10):  # valid records, far newer, absurd values
            rogue.sendto(encode_record(Record(1000 + i, 1000 + i, 0, (10**9,) * 6)), target)
        samples = reads(src, robot, kinematics, 5)
        assert src.status()["foreign"] == 10
        assert src.last_record is not None and src.last_record.rdt_sequence < 1000
    for s in samples:
        assert np.abs(s.wrench.force).max() < 100.0


def test_restart_without_hardware_bias_is_counted_and_followed(ctx, robot, kinematics) -> None:  # type: ignore[no-untyped-def]
    with embedded(ctx, robot, {"faults": {"rewind_after": 5}}) as src:
        samples = reads(src, robot, kinematics, 20)
        assert src.status()["ft_restarts"] == 1
    assert all(s.fresh for s in samples)


# -- faults that end the run ----------------------------------------------------------------------

def test_saturation_ends_the_run_at_that_record(ctx, robot, kinematics) -> None:  # type: ignore[no-untyped-def]
    saturated = Status.ERROR | Status.NETFT_SATURATION
    with embedded(ctx, robot, {"faults": {"status": saturated, "status_after": 5}}) as src:
        samples, err = read_until_error(src, robot, kinematics)
    assert isinstance(err, SensorStatusError)
    assert ("0x80020000 (error, saturation or A/D error) (netft bits)" in one_line(err)
            and "record 6" in str(err))
    assert all(s.fresh for s in samples) and len(samples) == 4  # records 2-5; 1 was at start


@pytest.mark.parametrize("max_missed", [0, 1, 3])
def test_stopped_stream_raises_after_max_missed_ticks(ctx, robot, kinematics, max_missed) -> None:  # type: ignore[no-untyped-def]
    with embedded(ctx, robot, {"faults": {"stop_after": 10}}, max_missed_ticks=max_missed) as src:
        samples, err = read_until_error(src, robot, kinematics)
        status = src.status()
    assert isinstance(err, StreamStoppedError)
    assert "for " + str(max_missed + 1) + " control ticks after rdt_sequence 10" in one_line(err)
    fresh = [s.fresh for s in samples]
    assert fresh == [True] * 9 + [False] * max_missed
    assert status["max_missed_in_row"] == max_missed + 1


def test_stalled_sensor_raises_after_the_missed_ticks(ctx, robot, kinematics) -> None:  # type: ignore[no-untyped-def]
    with embedded(ctx, robot, {"faults": {"stall_after": 8}}) as src:
        samples, err = read_until_error(src, robot, kinematics)
        status = src.status()
    assert isinstance(err, StreamStoppedError)
    assert "stalled: ft_sequence stuck" in one_line(err)
    assert [s.fresh for s in samples] == [True] * 7 + [False]
    assert status["ft_stalls"] == 2


def test_second_client_taking_the_stream_raises(ctx, robot, kinematics) -> None:  # type: ignore[no-untyped-def]
    with embedded(ctx, robot, {"faults": {"steal_after": 5}}) as src:
        samples, err = read_until_error(src, robot, kinematics)
        assert src.sim is not None and src.local_address is not None
        assert src.sim.owner != ("127.0.0.1", src.local_address[1])
    assert isinstance(err, StreamStoppedError)
    assert "another client took the stream" in one_line(err)
    assert sum(s.fresh for s in samples) >= 4 and not samples[-1].fresh


def test_restart_with_hardware_bias_ends_the_run(ctx, robot, kinematics) -> None:  # type: ignore[no-untyped-def]
    with embedded(ctx, robot, {"faults": {"rewind_after": 30}}, hardware_bias=True,
                  bias_settle=0.0) as src:
        _, err = read_until_error(src, robot, kinematics)
    assert isinstance(err, SensorRestartedError)
    assert "hardware bias taken at start-up is lost" in one_line(err)


# -- start-up errors: one line each ---------------------------------------------------------------

def test_no_sensor_at_the_address(ctx) -> None:  # type: ignore[no-untyped-def]
    override = {"counts_per_force": 1e6, "counts_per_torque": 1e6, "force_units": "N",
                "torque_units": "N-m"}
    with free_udp_port() as silent, MockRobot(MockRobotConfig(), ctx) as plain:
        port = silent.getsockname()[1]
        src = NetFTSource.from_options({"host": "127.0.0.1", "port": port, "timeout": 0.2,
                                        "scale": override}, ctx)
        with src, pytest.raises(NoSensorError) as info:
            src.bind(plain)
    msg = one_line(info.value)
    assert f"no RDT record from 127.0.0.1:{port} within 0.2 s" in msg


def test_http_unreachable_without_override(ctx) -> None:  # type: ignore[no-untyped-def]
    with socket.socket() as closed, MockRobot(MockRobotConfig(), ctx) as plain:
        closed.bind(("127.0.0.1", 0))  # bound, not listening: connection refused
        port = closed.getsockname()[1]
        src = NetFTSource.from_options({"host": "127.0.0.1", "http_port": port, "timeout": 0.5},
                                       ctx)
        with src, pytest.raises(SensorHttpError) as info:
            src.bind(plain)
    msg = one_line(info.value)
    assert f"http://127.0.0.1:{port}/netftapi2.xml" in msg and "refused" in msg
    assert "give [scale] counts_per_force" in msg


def test_http_error_status_without_override(ctx, robot) -> None:  # type: ignore[no-untyped-def]
    with pytest.raises(SensorHttpError) as info, embedded(ctx, robot,
                                                          {"faults": {"http_error": 500}}):
        pass
    assert "HTTP 500" in one_line(info.value)


def test_unknown_unit_served_by_the_sensor(ctx) -> None:  # type: ignore[no-untyped-def]
    with SimulatedSensor(SimSensorConfig()) as sensor, MockRobot(MockRobotConfig(), ctx) as plain:
        sensor.xml = lambda: netftapi2_xml(Scale(1e6, 1e6, "N", "N-m"), 1000.0).replace(  # type: ignore[method-assign]
            "<scfgtu>N-m", "<scfgtu>ft-poundal")
        host, port = sensor.address
        src = NetFTSource.from_options({"host": host, "port": port,
                                        "http_port": sensor.http_port}, ctx)
        with src, pytest.raises(UnknownUnitError) as info:
            src.bind(plain)
    assert "unknown torque unit 'ft-poundal'" in one_line(info.value)


def test_netft_sim_needs_a_robot_with_a_flange_sensor(ctx) -> None:  # type: ignore[no-untyped-def]
    with MockRobot(MockRobotConfig(), ctx) as plain:
        src = SimulatedNetFTSource.from_options({}, ctx)
        with src, pytest.raises(WrenchSourceError) as info:
            src.bind(plain)
        assert src.sim is None
    assert "needs a robot with a flange sensor" in one_line(info.value)


@pytest.mark.parametrize("host", ["10.1.2.3", "192.168.1.1"])
def test_netft_sim_only_on_loopback(ctx, host: str) -> None:  # type: ignore[no-untyped-def]
    with pytest.raises(ConfigError) as info:
        SimulatedNetFTSource.from_options({"host": host}, ctx)
    assert "host" in one_line(info.value) and "not a loopback address" in str(info.value)


@pytest.mark.parametrize("host", ["127.0.0.1", "127.0.0.2", "localhost"])
def test_netft_sim_serves_on_any_loopback_address(ctx, robot, kinematics, host: str) -> None:  # type: ignore[no-untyped-def]
    with embedded(ctx, robot, host=host) as src:
        reads(src, robot, kinematics, 2)
        assert src.sim is not None and src.status()["embedded_sim"]
        sensor_ip = src.sim.address[0]
    assert sensor_ip.startswith("127.")


def test_netft_sim_binds_the_ports_it_is_given(ctx, robot, kinematics) -> None:  # type: ignore[no-untyped-def]
    with free_udp_port() as udp, socket.socket() as tcp:
        tcp.bind(("127.0.0.1", 0))
        port, http_port = udp.getsockname()[1], tcp.getsockname()[1]
    with embedded(ctx, robot, port=port, http_port=http_port) as src:
        reads(src, robot, kinematics, 1)
        assert src.sim is not None
        assert (src.sim.address[1], src.sim.http_port) == (port, http_port)
        assert src.status()["sensor"] == f"127.0.0.1:{port}"


def test_netft_never_simulates_on_loopback(ctx, robot) -> None:  # type: ignore[no-untyped-def]
    # The negative control of netft-sim: the same robot, with a flange sensor, and a loopback
    # host. `netft` looks for a sensor there, finds none, and says so.
    override = {"counts_per_force": 1e6, "counts_per_torque": 1e6, "force_units": "N",
                "torque_units": "N-m"}
    with free_udp_port() as silent:
        port = silent.getsockname()[1]
        src = NetFTSource.from_options({"host": "127.0.0.1", "port": port, "timeout": 0.2,
                                        "scale": override}, ctx)
        with src, pytest.raises(NoSensorError):
            src.bind(robot)
    assert not hasattr(src, "sim")
    assert "embedded_sim" not in src.status()


@pytest.mark.parametrize("field", ["simulate", "sim"])
def test_netft_has_no_simulator_options(ctx, field: str) -> None:  # type: ignore[no-untyped-def]
    with pytest.raises(ConfigError) as info:
        NetFTSource.from_options({"host": "127.0.0.1", field: {} if field == "sim" else "auto"},
                                 ctx)
    msg = one_line(info.value)
    assert msg.startswith(f"netft options: {field}") and msg.endswith("unknown field")


def test_netft_sim_is_registered_with_its_own_options(ctx) -> None:  # type: ignore[no-untyped-def]
    assert registry.load("wrench", "netft-sim") is SimulatedNetFTSource
    assert registry.load("wrench", "netft") is NetFTSource
    with pytest.raises(ConfigError) as info:
        SimulatedNetFTSource.from_options({"sim": {"force_noiz": 0.1}}, ctx)
    assert "sim.force_noiz" in one_line(info.value)
    # The client's options are there too, with the meaning they have in `netft`.
    src = SimulatedNetFTSource.from_options({"max_missed_ticks": 3, "hardware_bias": True}, ctx)
    assert src.cfg.max_missed_ticks == 3 and src.cfg.hardware_bias


def test_read_before_bind_is_an_error(ctx, kinematics, robot) -> None:  # type: ignore[no-untyped-def]
    with NetFTSource.from_options({}, ctx) as src, pytest.raises(WrenchSourceError):
        state = robot.read()
        src.read(state, kinematics.compute(state.q))


# -- hardware bias --------------------------------------------------------------------------------

def test_no_hardware_bias_unless_asked(ctx, robot, kinematics) -> None:  # type: ignore[no-untyped-def]
    with embedded(ctx, robot) as src:
        reads(src, robot, kinematics, 3)
        assert src.sim is not None
        commands = [r.command for r, _ in src.sim.requests]
    assert commands == [Command.START_REALTIME]


def test_hardware_bias_is_compensated_in_other_poses(ctx, kinematics) -> None:  # type: ignore[no-untyped-def]
    # The sensor has its own offset, unknown to the tool config; the bias hides it and the
    # tool's weight at the start pose. In another pose, compensation must still give the hand.
    import time

    tool = ctx.tool.parameters()
    offset = np.array([1.5, -0.7, 2.0, 0.05, -0.02, 0.03])
    with FlangeRobot(ctx, kinematics, offset) as robot:
        with embedded(ctx, robot, hardware_bias=True, bias_settle=0.05) as src:
            assert src.sim is not None
            deadline = time.monotonic() + 10.0
            while len(src.sim.requests) < 2 and time.monotonic() < deadline:
                time.sleep(0.005)  # the sensor's request thread takes the bias request
            commands = [r.command for r, _ in src.sim.requests]
            reads(src, robot, kinematics, 2)  # at the bias pose
            q = robot.last_state().q.copy()
            q[5] += 0.6
            q[3] += 0.3
            robot.command(q)  # the mock is there at the next read
            robot.extra = HAND
            state = robot.read()
            kin = kinematics.compute(state.q)
            sample = src.read(state, kin)
    assert commands == [Command.START_REALTIME, Command.SOFTWARE_BIAS]
    hand = compensation.hand_wrench_in_sensor(sample.wrench, kin.R_base_sensor, tool)
    np.testing.assert_allclose(hand.as_array(), HAND.as_array(), atol=1e-5)


# -- the loop: a stream that stops makes the robot hold within two control ticks -------------------

class Collect:
    def __init__(self) -> None:
        self.ticks: list[loop.Tick] = []

    def write(self, tick: loop.Tick) -> None:
        self.ticks.append(tick)

    def close(self) -> None:
        pass


@pytest.mark.parametrize("fault", [{"stop_after": 40}, {"stall_after": 40}, {"steal_after": 40}])
def test_stream_that_stops_holds_the_robot_within_two_ticks(ctx, robot, kinematics, guide_config,
                                                            fault) -> None:  # type: ignore[no-untyped-def]
    params = session.control_params(guide_config, ctx.tool, read_limits())
    sink = Collect()
    with embedded(ctx, robot, {"faults": fault}) as src:
        out = loop.run(robot, src, kinematics, loop.ControlLaw(kinematics, params), [sink])
    assert not out.ok and out.reason.startswith("wrench source: ")
    assert "stream stopped" in out.reason or "stalled" in out.reason
    fresh = [t.sample.fresh for t in sink.ticks]
    last_fresh = max(i for i, f in enumerate(fresh) if f)
    # Tick last_fresh had the last record, tick last_fresh + 1 reused it, and tick
    # last_fresh + 2 held: no command after the one of last_fresh + 1.
    assert len(fresh) == last_fresh + 2
    assert len(robot.holds) == 1
    assert len(robot.commands) == len(sink.ticks) + 1  # every tick's command, then the hold
    np.testing.assert_array_equal(robot.holds[0], robot.commands[-2])


def test_latency_is_measured(ctx, robot, kinematics) -> None:  # type: ignore[no-untyped-def]
    with embedded(ctx, robot) as src:
        reads(src, robot, kinematics, 50)
        lat = src.status()["latency_us"]
    assert lat["samples"] == 50
    assert 0 <= lat["median_us"] <= lat["p99_us"] <= lat["max_us"]


# -- a reading no hand or tool can make -----------------------------------------------------------

def test_a_forged_jump_from_the_sensors_address_ends_the_run(ctx, robot, kinematics) -> None:  # type: ignore[no-untyped-def]
    # from record 21 on, records from the sensor's address carry 30 N more along y
    with embedded(ctx, robot, {"faults": {"forge_after": 20}}) as src:
        samples, err = read_until_error(src, robot, kinematics)
    assert isinstance(err, ImplausibleWrenchError)
    assert one_line(err).startswith("implausible reading: the force changed by 30.0 N "
                                    "(max_force_jump 20 N) from record 20 to 21")
    assert "the sensor's network must be trusted" in str(err)
    assert len(samples) == 19 and all(s.fresh for s in samples)  # records 2-20; 1 was at start
    assert max(abs(s.wrench.force[1] - samples[0].wrench.force[1]) for s in samples) < 1e-6


def test_a_forged_moment_jump_ends_the_run(ctx, robot, kinematics) -> None:  # type: ignore[no-untyped-def]
    forged = {"forge_after": 5, "forge_wrench": [0.0, 0.0, 0.0, 0.0, 0.0, 3.0]}
    with embedded(ctx, robot, {"faults": forged}) as src:
        _, err = read_until_error(src, robot, kinematics)
    assert "moment changed by 3.00 N·m (max_torque_jump 2 N·m) from record 5 to 6" in str(err)


def test_the_negative_control_a_forged_jump_under_the_bound_steers(ctx, robot, kinematics) -> None:  # type: ignore[no-untyped-def]
    # Within the bound (the check cannot see it), the forged force is what the loop gets:
    # why the sensor's network must be trusted (docs/safety.md).
    with embedded(ctx, robot, {"faults": {"forge_after": 20}}, max_force_jump=31.0) as src:
        samples = reads(src, robot, kinematics, 40)
        assert src.status()["largest_jump"]["force_N"] == pytest.approx(30.0, abs=1e-6)
    assert samples[-1].wrench.force[1] - samples[0].wrench.force[1] == pytest.approx(30.0)


def test_the_forged_jump_holds_the_robot(ctx, robot, kinematics, guide_config) -> None:  # type: ignore[no-untyped-def]
    params = session.control_params(guide_config, ctx.tool, read_limits())
    sink = Collect()
    with embedded(ctx, robot, {"faults": {"forge_after": 40}}) as src:
        out = loop.run(robot, src, kinematics, loop.ControlLaw(kinematics, params), [sink],
                       lambda s: "done" if s.time >= 0.2 else None)
    assert not out.ok and out.reason.startswith("wrench source: implausible reading: ")
    assert len(robot.holds) == 1 and len(sink.ticks) >= 30
    fy = [t.sample.wrench.force[1] for t in sink.ticks]
    assert max(fy) - min(fy) < 1e-6  # no tick ran on a forged record
    np.testing.assert_array_equal(robot.holds[0], robot.commands[-2])


def test_the_jump_bounds_are_hard(ctx) -> None:  # type: ignore[no-untyped-def]
    for field, value in (("max_force_jump", 301.0), ("max_torque_jump", 51.0),
                         ("max_force_jump", 0.0)):
        with pytest.raises(ConfigError, match=field):
            NetFTSource.from_options({field: value}, ctx)
