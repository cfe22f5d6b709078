"""Net F/T start-up and rates against the simulated sensor, its HTTP pages as public clients
read them, ft_sequence at the internal rate, restarts, status names per family, kgf·cm."""

from __future__ import annotations

import logging
import time
import urllib.request
import xml.etree.ElementTree as ET
from collections.abc import Iterator

import numpy as np
import pytest
from hg_netft.calibration import KGF, Scale, parse_sensor_config, torque_factor
from hg_netft.codec import Device, Record, Status, encode_record
from hg_netft.source import NetFTSource, NoSensorError, SlowStreamError
from hg_netft.stream import MAX_SAMPLES_PER_RECORD, SensorRestartedError, StreamTracker
from hg_netft_sim.sim import SimSensorConfig, SimulatedSensor
from hg_netft_sim.source import SimulatedNetFTSource
from test_netft_source import FlangeRobot

from hgcli.api import PluginContext

QUIET = {"force_noise": 0.0, "torque_noise": 0.0}
DAYS_5 = 5 * 86400.0  # 5 days of samples at 7 kHz: 3.02e9, past 2^31 (3.55 days)


@pytest.fixture
def ctx(tool) -> PluginContext:  # type: ignore[no-untyped-def]
    return PluginContext(tool=tool, period=0.001)  # a 1 kHz control loop


@pytest.fixture
def robot(ctx: PluginContext, kinematics) -> Iterator[FlangeRobot]:  # type: ignore[no-untyped-def]
    with FlangeRobot(ctx, kinematics) as r:
        yield r


def plain_source(ctx: PluginContext, sensor: SimulatedSensor, **options: object) -> NetFTSource:
    host, port = sensor.address
    return NetFTSource.from_options({"host": host, "port": port, "http_port": sensor.http_port,
                                     **options}, ctx)


# ---- the start request, retried -------------------------------------------------------------

@pytest.mark.parametrize("lost", [1, 3])
def test_lost_start_requests_are_sent_again(ctx, robot, lost: int) -> None:  # type: ignore[no-untyped-def]
    sim = {**QUIET, "faults": {"ignore_requests": lost}}
    src = SimulatedNetFTSource.from_options({"sim": sim}, ctx)
    with src:
        src.bind(robot)
        assert src.last_record is not None
        status = src.status()
    assert status["start_requests"] == lost + 1


def test_no_answer_at_all_names_the_cause_and_the_requests(ctx, robot) -> None:  # type: ignore[no-untyped-def]
    sim = {**QUIET, "faults": {"ignore_requests": 1000}}
    src = SimulatedNetFTSource.from_options({"sim": sim, "timeout": 0.5}, ctx)
    t0 = time.perf_counter()
    with src, pytest.raises(NoSensorError) as info:
        src.bind(robot)
    took = time.perf_counter() - t0
    text = str(info.value)
    assert "\n" not in text and "within 0.5 s of the start request (sent " in text
    assert "answers HTTP but sends nothing over UDP" in text and "firewall" in text
    requests = int(text.split("(sent ")[1].split(" ")[0])
    # 0, 50, 150, 350 ms (doubling up to 400 ms): 4 within 0.5 s, fewer when the waits
    # oversleep; never the 10 of a fixed 50 ms retry
    assert 2 <= requests <= 6
    assert took < 2.0


def test_start_requests_back_off(ctx, robot) -> None:  # type: ignore[no-untyped-def]
    with SimulatedSensor(SimSensorConfig(**QUIET, rate_hz=2000.0,
                                         faults={"ignore_requests": 1000})) as sensor:
        src = plain_source(ctx, sensor, timeout=1.2)
        with src:  # (closing sends a stop request, which would be lost too)
            with pytest.raises(NoSensorError):
                src.bind(robot)
            for _ in range(100):  # the sensor's request thread may not have seen the last yet
                if sensor.status()["injected"].get("ignore_requests") == src.start_requests:
                    break
                time.sleep(0.005)
            lost = sensor.status()["injected"]["ignore_requests"]
    # at 0, .05, .15, .35, .75 and 1.15 s (doubling, at most 0.4 s apart), not every 50 ms
    assert lost == src.start_requests and 4 <= lost <= 8


# ---- the RDT rate against the control rate --------------------------------------------------

def test_an_rdt_rate_below_the_control_rate_is_refused(ctx, robot) -> None:  # type: ignore[no-untyped-def]
    with SimulatedSensor(SimSensorConfig(**QUIET, rate_hz=500.0)) as sensor:
        src = plain_source(ctx, sensor)
        with src, pytest.raises(SlowStreamError) as info:
            src.bind(robot)
    text = str(info.value)
    assert "\n" not in text and "500 records/s (comrdtrate)" in text
    assert "1000 control ticks/s" in text and "comrdtrate=2000" in text
    assert "allow_slow_rdt = true" in text
    assert not sensor.requests  # refused before the stream was started


def test_allow_slow_rdt_runs_with_a_warning(ctx, robot, caplog) -> None:  # type: ignore[no-untyped-def]
    caplog.set_level(logging.WARNING, logger="hg_netft.source")
    with SimulatedSensor(SimSensorConfig(**QUIET, rate_hz=500.0)) as sensor:
        src = plain_source(ctx, sensor, allow_slow_rdt=True)
        with src:
            src.bind(robot)
    assert any("less than twice the control rate" in r.message for r in caplog.records)


@pytest.mark.parametrize(("rate", "warned"), [(1500.0, True), (2000.0, False), (7000.0, False)])
def test_a_warning_below_twice_the_control_rate(ctx, robot, caplog, rate: float,  # type: ignore[no-untyped-def]
                                                warned: bool) -> None:
    caplog.set_level(logging.WARNING, logger="hg_netft.source")
    with SimulatedSensor(SimSensorConfig(**QUIET, rate_hz=rate)) as sensor:
        src = plain_source(ctx, sensor)
        with src:
            src.bind(robot)
            assert src.status()["rdt_rate_hz"] == rate
    assert any("less than twice" in r.message for r in caplog.records) is warned


# ---- the HTTP pages, read as public clients read them ---------------------------------------

def _get(sensor: SimulatedSensor, page: str) -> str:
    url = f"http://127.0.0.1:{sensor.http_port}/{page}"
    opener = urllib.request.build_opener(urllib.request.ProxyHandler({}))
    with opener.open(url, timeout=2.0) as r:
        return r.read().decode("utf-8")


def _between(text: str, tag: str) -> str:
    """What a client that splits the page at ``<tag>`` and ``</tag>`` gets."""
    return text.split(f"<{tag}>")[1].split(f"</{tag}>")[0]


def test_the_configuration_and_calibration_pages_serve_what_clients_read() -> None:
    cfg = SimSensorConfig(**QUIET, counts_per_force=1e6, counts_per_torque=1e3,
                          torque_units="N-mm", rate_hz=2000.0)
    with SimulatedSensor(cfg) as sensor:
        root = _get(sensor, "netftapi2.xml")
        # the vendor's Java demo: the active configuration, then that configuration's page,
        # its calibration's page and its fields
        active = int(_between(root, "setcfgsel"))
        config = _get(sensor, f"netftapi2.xml?index={active}")
        calibration = _get(sensor, f"netftcalapi.xml?index={int(_between(config, 'cfgcalsel'))}")
        plain_cal = _get(sensor, "netftcalapi.xml")
    assert _between(calibration, "calsn") == "FT-SIM-0001" and _between(config, "cfgnam")
    assert float(_between(config, "cfgcpf")) == 1e6 and float(_between(config, "cfgcpt")) == 1e3
    assert int(_between(config, "comrdtrate")) == 2000  # an integer, as the demo parses it
    ratings = [float(v) for v in _between(config, "cfgmr").split(";")]
    assert len(ratings) == 6 and min(ratings) > 0
    assert [int(v) for v in _between(config, "setbias").split(";")] == [0] * 6
    # the C++ and Python clients: the calibration record's counts per unit
    cal = ET.fromstring(plain_cal)
    assert cal.tag == "netftCalibration"
    fields = {child.tag: child.text for child in cal}
    assert float(fields["calcpf"]) == 1e6 and float(fields["calcpt"]) == 1e3
    assert (fields["scalfu"], fields["scaltu"]) == ("N", "N-mm")
    # a client that deserialises the calibration page into integers and strings
    for tag in ("comrdtbsiz", "setuserfilter", "comrdtrate", "runrate"):
        assert int(fields[tag]) >= 0, tag
    assert int(fields["runrate"]) == 7000
    # and hgcli's own reading of the configuration
    parsed = parse_sensor_config(config)
    assert parsed.rdt_rate_hz == 2000.0 and parsed.device is Device.NETFT


def test_the_bias_shows_in_setbias() -> None:
    from hg_netft.codec import Command, Request, encode_request

    with SimulatedSensor(SimSensorConfig(**QUIET), lockstep=True) as sensor:
        from hgcli.api import Wrench

        sensor.feed(Wrench(np.array([1.0, 2.0, 3.0]), np.array([0.1, 0.2, 0.3])))
        import socket

        s = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
        s.sendto(encode_request(Request(Command.SOFTWARE_BIAS)), sensor.address)
        for _ in range(200):
            if sensor.requests:
                break
            time.sleep(0.005)
        s.close()
        page = _get(sensor, "netftapi2.xml")
    assert [int(v) for v in _between(page, "setbias").split(";")] == [
        1_000_000, 2_000_000, 3_000_000, 100_000, 200_000, 300_000]


# ---- ft_sequence at the internal rate, restarts ----------------------------------------------

def test_ft_sequence_counts_internal_samples_on_the_wall_clock_stream() -> None:
    import socket

    from hg_netft.codec import Command, Request, decode_datagram, encode_request

    with SimulatedSensor(SimSensorConfig(**QUIET, rate_hz=1000.0, uptime_s=100.0)) as sensor:
        s = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
        s.bind(("127.0.0.1", 0))
        s.settimeout(1.0)
        s.sendto(encode_request(Request(Command.START_REALTIME, 20)), sensor.address)
        records = [decode_datagram(s.recvfrom(1024)[0])[0] for _ in range(20)]
        s.close()
    ft = np.array([r.ft_sequence for r in records])
    assert ft[0] == 100 * 7000 + 7
    assert set(np.diff(ft)) == {7}  # 7000 Hz inside, 1000 Hz out


def test_a_restart_is_seen_whatever_the_counter_was() -> None:
    """ft_sequence = 3.02e9 after 5 days at 7 kHz: a restart to 7 is a step of 1.27e9 forward
    in uint32 arithmetic, which a half-range comparison takes for new data."""
    t = StreamTracker()
    ft0 = int(DAYS_5 * 7000)
    for i in range(1, 4):
        assert t.check(Record(i, ft0 + 7 * i, 0, (0,) * 6))
    assert t.check(Record(4, 7, 0, (0,) * 6))
    assert t.counters.ft_restarts == 1
    with pytest.raises(SensorRestartedError):
        fatal = StreamTracker(restart_is_fatal=True)
        fatal.check(Record(1, ft0, 0, (0,) * 6))
        fatal.check(Record(2, 7, 0, (0,) * 6))


def test_the_counter_wrapping_is_not_a_restart() -> None:
    t = StreamTracker()
    for i, ft in enumerate([2**32 - 14, 2**32 - 7, 0, 7], start=1):
        assert t.check(Record(i, ft, 0, (0,) * 6))
    assert t.counters.ft_restarts == 0
    # a gap of 10 records at the slowest rate is still forward, not a restart
    assert t.check(Record(15, 7 + 10 * MAX_SAMPLES_PER_RECORD, 0, (0,) * 6))
    assert t.counters.ft_restarts == 0


def test_a_sensor_restart_after_five_days_is_detected_end_to_end(ctx, robot, kinematics) -> None:  # type: ignore[no-untyped-def]
    sim = {**QUIET, "uptime_s": DAYS_5, "faults": {"rewind_after": 5}}
    src = SimulatedNetFTSource.from_options({"sim": sim}, ctx)
    with src:
        src.bind(robot)
        for _ in range(10):
            state = robot.read()
            src.read(state, kinematics.compute(state.q))
        assert src.status()["ft_restarts"] == 1
    biased = SimulatedNetFTSource.from_options({"sim": sim, "hardware_bias": True,
                                                "bias_settle": 0.0}, ctx)
    with biased, pytest.raises(SensorRestartedError):
        biased.bind(robot)
        for _ in range(10):
            state = robot.read()
            biased.read(state, kinematics.compute(state.q))


def test_a_restarted_rdt_sequence_is_followed_and_counted(ctx, robot, kinematics) -> None:  # type: ignore[no-untyped-def]
    """rdt_sequence starts again at 1 while the records go on (a late copy of a start
    request): the readings are new, the run goes on."""
    src = SimulatedNetFTSource.from_options(
        {"sim": {**QUIET, "faults": {"restart_rdt_after": 10}}}, ctx)
    with src:
        src.bind(robot)
        fresh = []
        for _ in range(30):
            state = robot.read()
            fresh.append(src.read(state, kinematics.compute(state.q)).fresh)
        status = src.status()
    assert all(fresh) and status["rdt_restarts"] == 1 and status["stale"] == 0


def test_tracker_rdt_restart_against_reordering() -> None:
    t = StreamTracker()
    for i in range(1, 6):
        t.check(Record(i, 7 * i, 0, (0,) * 6))
    assert not t.check(Record(3, 21, 0, (0,) * 6))  # reordered: an older sample
    assert not t.check(Record(5, 35, 0, (0,) * 6))  # duplicate
    assert t.check(Record(1, 42, 0, (0,) * 6))  # restarted: a newer sample
    assert t.check(Record(2, 49, 0, (0,) * 6))
    assert (t.counters.stale, t.counters.rdt_restarts) == (2, 1)


# ---- status names per family, kgf·cm ------------------------------------------------------------

@pytest.mark.parametrize(("device", "bit", "name"), [
    ("netft", Status.NETFT_SATURATION, "saturation or A/D error) (netft bits)"),
    ("axia", Status.SATURATION, "saturation (F/T out of range)) (axia bits)")])
def test_status_errors_name_the_bits_of_the_sensor_s_family(ctx, robot, kinematics, device: str,  # type: ignore[no-untyped-def]
                                                            bit: int, name: str) -> None:
    from hg_netft.stream import SensorStatusError

    sim = {**QUIET, "device": device, "faults": {"status": Status.ERROR | bit,
                                                 "status_after": 3}}
    src = SimulatedNetFTSource.from_options({"sim": sim}, ctx)
    with src, pytest.raises(SensorStatusError) as info:
        src.bind(robot)
        for _ in range(10):
            state = robot.read()
            src.read(state, kinematics.compute(state.q))
    assert name in str(info.value)
    assert src.status()["device"] == device


def test_kg_cm_is_kgf_cm() -> None:
    assert torque_factor("kg-cm") == torque_factor("kgf-cm") == KGF * 0.01
    scale = Scale(1000.0, 100.0, "kgf", "kg-cm")
    assert np.allclose(scale.to_wrench((1000, 0, 0, 100, 0, 0)).torque, [KGF * 0.01, 0, 0])


def test_a_sensor_reporting_kg_cm_is_read(ctx, robot, kinematics) -> None:  # type: ignore[no-untyped-def]
    src = SimulatedNetFTSource.from_options(
        {"sim": {**QUIET, "torque_units": "kg-cm", "counts_per_torque": 1000.0}}, ctx)
    with src:
        src.bind(robot)
        assert src.scale is not None and src.scale.torque_units == "kg-cm"


def test_wrapped_record_bytes_round_trip() -> None:
    assert len(encode_record(Record(1, 2**32 - 1, 0, (0,) * 6))) == 36
