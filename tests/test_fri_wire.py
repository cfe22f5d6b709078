"""The FRI hot path's own reader and writer (hg_iiwa.wire) against the generated classes:
the same values, the same errors, and the fast path actually taken for the usual messages."""

from __future__ import annotations

import dataclasses
import struct

import numpy as np
import pytest
from google.protobuf import descriptor_pb2, descriptor_pool, message_factory
from hg_iiwa import codec, wire
from hg_iiwa import fri_pb2 as pb
from hg_iiwa.codec import Framing, FriDecodeError
from hg_iiwa.messages import (
    ClientCommandMode,
    Command,
    ControlMode,
    DriveState,
    IpoData,
    Monitoring,
    OperationMode,
    OverlayType,
    Quality,
    SafetyState,
    SessionState,
)
from hypothesis import given, settings
from hypothesis import strategies as st

u32 = st.integers(0, 2**32 - 1)
# finite doubles of every magnitude: -0.0, subnormals, the largest ones (sums overflow)
finite = st.floats(allow_nan=False, allow_infinity=False, width=64) | st.sampled_from(
    [-0.0, 0.0, 5e-324, -5e-324, 2.2250738585072014e-308, 1.7976931348623157e308,
     -1.7976931348623157e308])
joints = st.lists(finite, min_size=7, max_size=7).map(np.array)
maybe_joints = st.none() | joints


def _enum(kind):  # noqa: ANN001, ANN202
    return st.sampled_from(list(kind))


ipo_data = st.builds(
    IpoData, q_ipo=maybe_joints, client_command_mode=st.none() | _enum(ClientCommandMode),
    overlay_type=st.none() | _enum(OverlayType),
    tracking_performance=st.none() | finite | st.just(float("nan")))

monitoring = st.builds(
    Monitoring, sequence=u32, reflected_sequence=u32, session_state=_enum(SessionState),
    quality=_enum(Quality), send_period_ms=st.none() | u32,
    receive_multiplier=st.none() | u32,
    safety_state=st.none() | _enum(SafetyState), operation_mode=st.none() | _enum(OperationMode),
    control_mode=st.none() | _enum(ControlMode),
    drive_states=st.lists(_enum(DriveState), max_size=7).map(tuple),
    q_measured=maybe_joints, tau_measured=maybe_joints, q_commanded=maybe_joints,
    tau_commanded=maybe_joints, tau_external=maybe_joints,
    external_force=st.none() | st.lists(finite, min_size=6, max_size=6).map(np.array),
    timestamp=st.none() | st.tuples(u32, u32),
    ipo=st.none() | ipo_data,
    io=st.lists(st.tuples(st.text(max_size=12), st.sampled_from([0.0, 1.0])),
                max_size=3).map(tuple),
)


def _packed_classes() -> tuple[type, type]:
    """The monitoring and command messages with JointValues.value packed (same field numbers)."""
    proto = descriptor_pb2.FileDescriptorProto.FromString(pb.DESCRIPTOR.serialized_pb)
    proto.name = "hg_iiwa/fri_packed_test.proto"
    for m in proto.message_type:
        if m.name == "JointValues":
            m.field[0].options.packed = True
    pool = descriptor_pool.DescriptorPool()
    pool.Add(proto)
    return tuple(  # type: ignore[return-value]
        message_factory.GetMessageClass(pool.FindMessageTypeByName(f"hgcli.fri.{name}"))
        for name in ("FRIMonitoringMessage", "FRICommandMessage"))


PackedMonitoring, _ = _packed_classes()


def _payload(msg: Monitoring, packed: bool) -> bytes:
    data = codec.encode_monitoring(msg, Framing.RAW)
    return PackedMonitoring.FromString(data).SerializeToString() if packed else data


def _same_value(a: object, b: object) -> bool:
    if isinstance(a, np.ndarray) or isinstance(b, np.ndarray):
        return (isinstance(a, np.ndarray) and isinstance(b, np.ndarray) and a.dtype == b.dtype
                and a.shape == b.shape and np.array_equal(a, b)
                and bool(np.all(np.signbit(a) == np.signbit(b))))
    if isinstance(a, IpoData) or isinstance(b, IpoData):
        return (type(a) is type(b) and all(_same_value(getattr(a, f), getattr(b, f))
                                           for f in IpoData.__dataclass_fields__))
    if isinstance(a, float) and isinstance(b, float) and a != a:
        return b != b
    if isinstance(a, tuple) and isinstance(b, tuple):
        return len(a) == len(b) and all(_same_value(x, y) for x, y in zip(a, b, strict=True))
    return type(a) is type(b) and a == b


def assert_same(a: Monitoring, b: Monitoring) -> None:
    assert type(a) is type(b) is Monitoring
    for f in Monitoring.__dataclass_fields__:
        assert _same_value(getattr(a, f), getattr(b, f)), f


def _outcome(decode, datagram: bytes, framing: Framing):  # noqa: ANN001, ANN202
    try:
        return decode(datagram, framing)
    except FriDecodeError as err:
        return ("error", err.kind, str(err))


def assert_same_outcome(datagram: bytes, framing: Framing) -> None:
    fast = _outcome(codec.decode_monitoring, datagram, framing)
    ref = _outcome(codec.decode_monitoring_pb, datagram, framing)
    if isinstance(ref, tuple):
        assert fast == ref
    else:
        assert isinstance(fast, Monitoring)
        assert_same(fast, ref)


# ---- (a) the usual messages: the fast path is taken and equals the generated classes -------

@settings(max_examples=400, deadline=None)
@given(msg=monitoring, packed=st.booleans(), framing=st.sampled_from(list(Framing)))
def test_fast_reader_equals_generated_classes_and_is_taken(
        msg: Monitoring, packed: bool, framing: Framing) -> None:
    payload = _payload(msg, packed)
    fast = wire.read_monitoring(payload)
    assert fast is not None  # canonical messages never fall back
    ref = codec.decode_monitoring_pb(codec.frame(payload, framing), framing)
    assert_same(fast, ref)
    assert_same(codec.decode_monitoring(codec.frame(payload, framing), framing), ref)


@settings(max_examples=100, deadline=None)
@given(entries=st.lists(st.tuples(st.text(max_size=8), st.sampled_from(range(3)),
                                  st.sampled_from(range(2)), st.none() | st.integers(0, 2**64 - 1),
                                  st.none() | finite), max_size=4))
def test_io_values_digital_and_analog(entries: list) -> None:
    m = pb.FRIMonitoringMessage.FromString(codec.encode_monitoring(
        Monitoring(sequence=1, reflected_sequence=1, session_state=SessionState.IDLE,
                   quality=Quality.GOOD), Framing.RAW))
    for name, kind, direction, digital, analog in entries:
        io = m.monitorData.readIORequest.add()
        io.name, io.type, io.direction = name, kind, direction
        if digital is not None:
            io.digitalValue = digital
        if analog is not None:
            io.analogValue = analog
    payload = m.SerializeToString()
    fast = wire.read_monitoring(payload)
    assert fast is not None
    assert_same(fast, codec.decode_monitoring_pb(payload, Framing.RAW))


def test_fast_message_is_frozen_with_independent_writable_arrays() -> None:
    q = np.linspace(-1.0, 1.0, 7)
    msg = Monitoring(sequence=3, reflected_sequence=2, session_state=SessionState.COMMANDING_ACTIVE,
                     quality=Quality.EXCELLENT, q_measured=q, tau_measured=q + 1,
                     q_commanded=q + 2, tau_commanded=q + 3, tau_external=q + 4,
                     ipo=IpoData(q + 5, ClientCommandMode.POSITION, OverlayType.JOINT, 1.0))
    fast = wire.read_monitoring(codec.encode_monitoring(msg, Framing.RAW))
    assert fast is not None
    with pytest.raises(dataclasses.FrozenInstanceError):
        fast.sequence = 4  # type: ignore[misc]
    with pytest.raises(dataclasses.FrozenInstanceError):
        fast.ipo.q_ipo = None  # type: ignore[union-attr, misc]
    assert dataclasses.replace(fast, sequence=9).sequence == 9
    arrays = [fast.q_measured, fast.tau_measured, fast.q_commanded, fast.tau_commanded,
              fast.tau_external, fast.ipo.q_ipo]  # type: ignore[union-attr]
    for k, a in enumerate(arrays):
        assert a.dtype == np.float64 and a.shape == (7,) and a.flags.writeable
        assert a.flags.c_contiguous and a.flags.aligned
        np.testing.assert_array_equal(a, q + k)
    arrays[0][:] = -7.0  # writing one array touches no other
    for k, a in enumerate(arrays[1:], start=1):
        np.testing.assert_array_equal(a, q + k)


def _varint_length(v: int) -> int:
    return max(1, (v.bit_length() + 6) // 7)


def _same_length(data: st.DataObject, v: int) -> int:
    """Another uint32 whose varint has as many bytes as ``v``'s."""
    k = _varint_length(v)
    low = 0 if k == 1 else 1 << 7 * (k - 1)
    return data.draw(st.integers(low, min(2**32 - 1, (1 << 7 * k) - 1)))


@settings(max_examples=300, deadline=None)
@given(msg=monitoring, data=st.data())
def test_next_message_of_a_layout_is_read_from_the_layout(
        msg: Monitoring, data: st.DataObject) -> None:
    """A message like the last one but for its counters, time stamp and doubles is read without
    the field-by-field walk, and still equals the generated classes' decoding."""
    first = codec.encode_monitoring(msg, Framing.RAW)
    assert_same(wire.read_monitoring(first), codec.decode_monitoring_pb(first, Framing.RAW))

    def new(a: np.ndarray | None, n: int = 7) -> np.ndarray | None:
        return None if a is None else np.array(data.draw(st.lists(finite, min_size=n, max_size=n)))

    ipo = msg.ipo and dataclasses.replace(
        msg.ipo, q_ipo=new(msg.ipo.q_ipo), tracking_performance=(
            None if msg.ipo.tracking_performance is None else data.draw(finite)))
    stamp = msg.timestamp and (_same_length(data, msg.timestamp[0]),
                               _same_length(data, msg.timestamp[1]))
    second = dataclasses.replace(
        msg, sequence=_same_length(data, msg.sequence),
        reflected_sequence=_same_length(data, msg.reflected_sequence), timestamp=stamp, ipo=ipo,
        q_measured=new(msg.q_measured), tau_measured=new(msg.tau_measured),
        q_commanded=new(msg.q_commanded), tau_commanded=new(msg.tau_commanded),
        tau_external=new(msg.tau_external), external_force=new(msg.external_force, 6))
    payload = codec.encode_monitoring(second, Framing.RAW)
    assert len(payload) == len(first)
    walk, wire._read = wire._read, None  # type: ignore[assignment]  # a walk would fail
    try:
        fast = wire.read_monitoring(payload)
    finally:
        wire._read = walk
    assert fast is not None
    assert_same(fast, codec.decode_monitoring_pb(payload, Framing.RAW))


# ---- (b) anything else: the same value or the same error as the generated classes ----------

def _canonical() -> bytes:
    q = np.deg2rad([0.0, 30.0, 0.0, -90.0, 0.0, 60.0, 0.0])
    return codec.encode_monitoring(Monitoring(
        sequence=300, reflected_sequence=299, session_state=SessionState.COMMANDING_ACTIVE,
        quality=Quality.EXCELLENT, send_period_ms=1, receive_multiplier=1,
        safety_state=SafetyState.NORMAL_OPERATION, operation_mode=OperationMode.AUTOMATIC_MODE,
        control_mode=ControlMode.POSITION_CONTROLMODE, drive_states=(DriveState.ACTIVE,) * 7,
        q_measured=q, tau_measured=q, q_commanded=q, tau_commanded=q, tau_external=q,
        external_force=np.arange(6.0), timestamp=(1_766_000_000, 123_456_789),
        ipo=IpoData(q, ClientCommandMode.POSITION, OverlayType.JOINT, 1.0),
        io=(("MediaFlange.UserButton", 1.0),)), Framing.RAW)


def test_every_single_byte_change_of_a_usual_message() -> None:
    """Each byte of a usual message replaced by several values, one at a time."""
    data = _canonical()
    assert wire.read_monitoring(data) is not None
    taken = fell_back = 0
    for i, b in enumerate(data):
        for v in {b ^ 0x01, b ^ 0x80, b ^ 0x7F, 0x00, 0xFF, (b + 1) & 0xFF}:
            changed = data[:i] + bytes([v]) + data[i + 1:]
            assert_same_outcome(changed, Framing.RAW)
            if wire.read_monitoring(changed) is None:
                fell_back += 1
            else:
                taken += 1
    # both paths are exercised: changed values read fast, changed structure falls back
    assert taken > 1000 and fell_back > 300, (taken, fell_back)


def test_every_truncation_and_one_byte_insertion() -> None:
    data = _canonical()
    for i in range(len(data) + 1):
        assert_same_outcome(data[:i], Framing.RAW)
        for v in (0x00, 0x08, 0x0A, 0x80):
            assert_same_outcome(data[:i] + bytes([v]) + data[i:], Framing.RAW)


@settings(max_examples=300, deadline=None)
@given(msg=monitoring, packed=st.booleans(), framing=st.sampled_from(list(Framing)),
       edits=st.lists(st.tuples(st.sampled_from(["set", "insert", "delete", "truncate"]),
                                st.integers(0, 2000), st.binary(min_size=1, max_size=3)),
                      min_size=1, max_size=3))
def test_mutated_datagrams_give_the_generated_classes_outcome(
        msg: Monitoring, packed: bool, framing: Framing, edits: list) -> None:
    data = bytearray(_payload(msg, packed))
    for op, at, chunk in edits:
        at %= len(data) + 1
        if op == "set":
            data[at:at + len(chunk)] = chunk
        elif op == "insert":
            data[at:at] = chunk
        elif op == "delete":
            del data[at:at + len(chunk)]
        else:
            del data[at:]
        if not data:
            break
    assert_same_outcome(codec.frame(bytes(data), framing), framing)


# ---- negative controls: the fast reader falls back, the generated classes decide -----------

def test_unknown_field_falls_back_and_is_ignored_as_today() -> None:
    data = _canonical() + b"\x38\x05"  # top-level field 7 (unknown), varint 5
    assert wire.read_monitoring(data) is None
    assert_same(codec.decode_monitoring(data, Framing.RAW),
                codec.decode_monitoring_pb(_canonical(), Framing.RAW))


def test_non_finite_joint_value_falls_back_and_fails_as_today() -> None:
    msg = codec.decode_monitoring(_canonical(), Framing.RAW)  # its layout is remembered
    for bad in (np.nan, np.inf, -np.inf):
        q = msg.q_measured.copy()  # type: ignore[union-attr]
        q[3] = bad
        data = codec.encode_monitoring(dataclasses.replace(msg, tau_external=q), Framing.RAW)
        assert wire.read_monitoring(data) is None
        with pytest.raises(FriDecodeError) as err:
            codec.decode_monitoring(data, Framing.RAW)
        assert err.value.kind == "non-finite" and "externalTorque" in str(err.value)


def test_repeated_submessage_and_unknown_enum_fall_back() -> None:
    data = _canonical()
    m = pb.FRIMonitoringMessage.FromString(data)
    extra = pb.FRIMonitoringMessage()
    extra.monitorData.measuredTorque.value.extend([0.0] * 7)
    doubled = data + extra.SerializePartialToString()  # merged: measuredTorque gets 14 values
    assert wire.read_monitoring(doubled) is None
    with pytest.raises(FriDecodeError) as err:
        codec.decode_monitoring(doubled, Framing.RAW)
    assert err.value.kind == "joint-array"
    ci = m.connectionInfo.SerializeToString()
    bad = data.replace(b"\x22" + bytes([len(ci)]) + ci,
                       b"\x22" + bytes([len(ci)]) + ci.replace(b"\x08\x04", b"\x08\x07", 1))
    assert bad != data and wire.read_monitoring(bad) is None  # sessionState 7: not in the enum
    with pytest.raises(FriDecodeError) as err:
        codec.decode_monitoring(bad, Framing.RAW)
    assert err.value.kind == "incomplete"


# ---- (c) commands: the written bytes are SerializeToString's --------------------------------

wrench = st.lists(finite, min_size=6, max_size=6).map(np.array)
command = st.builds(
    Command, sequence=u32, reflected_sequence=u32, q=maybe_joints, tau=maybe_joints,
    wrench=st.none() | wrench, has_command_data=st.booleans(),
    message_identifier=st.just(0x34001) | u32)


@settings(max_examples=400, deadline=None)
@given(cmd=command, framing=st.sampled_from(list(Framing)))
def test_written_commands_equal_the_generated_classes(cmd: Command, framing: Framing) -> None:
    fast = wire.write_command(cmd)
    assert fast is not None
    assert fast == codec.encode_command_pb(cmd, Framing.RAW)
    assert codec.encode_command(cmd, framing) == codec.encode_command_pb(cmd, framing)


def _encoded(encode, cmd: Command):  # noqa: ANN001, ANN202
    try:
        return encode(cmd, Framing.RAW)
    except Exception as err:  # noqa: BLE001 - the same exception is the point
        return (type(err), str(err))


@pytest.mark.parametrize("cmd", [
    Command(sequence=1, reflected_sequence=2, io=(("Out1", 1.0),)),
    Command(sequence=-1, reflected_sequence=2),
    Command(sequence=2**32, reflected_sequence=2),
    Command(sequence=1.0, reflected_sequence=2),  # type: ignore[arg-type]
    Command(sequence=True, reflected_sequence=2),  # type: ignore[arg-type]
    Command(sequence=np.uint32(5), reflected_sequence=2),  # type: ignore[arg-type]
    Command(sequence=1, reflected_sequence=2, q=np.zeros(6)),
    Command(sequence=1, reflected_sequence=2, tau=np.zeros((7, 1))),
    Command(sequence=1, reflected_sequence=2, q=np.zeros(6), tau=np.zeros(8)),
    Command(sequence=1, reflected_sequence=2, wrench=np.zeros(3)),
    Command(sequence=1, reflected_sequence=2, wrench=np.zeros(0)),
    Command(sequence=1, reflected_sequence=2, q=[0.0] * 7, tau=np.arange(7, dtype=np.float32)),
    Command(sequence=1, reflected_sequence=2, q=np.full(7, np.nan), message_identifier=-3),
])
def test_unusual_commands_fall_back_to_the_generated_classes(cmd: Command) -> None:
    assert _encoded(codec.encode_command, cmd) == _encoded(codec.encode_command_pb, cmd)


def test_command_joint_values_are_unpacked_in_field_order() -> None:
    q = np.arange(7.0)
    data = wire.write_command(Command(sequence=1, reflected_sequence=2, q=q, tau=-q))
    assert data is not None
    assert data[:11] == b"\x0a\x08\x08\x81\x80\x0d\x10\x01\x18\x02\x12"
    joint = b"".join(b"\x09" + struct.pack("<d", v) for v in q)
    assert b"\x0a\x3f" + joint in data and data.index(b"\x0a\x3f") < data.index(b"\x1a\x3f")
