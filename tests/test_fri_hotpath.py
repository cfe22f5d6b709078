"""The FRI client's hot path: the direct command encoder, reused decoding objects, and the
garbage collector at idle moments (hg_iiwa.codec, hg_iiwa.realtime)."""

from __future__ import annotations

import gc
import threading

import numpy as np
import pytest
from hg_iiwa import codec, realtime
from hg_iiwa import fri_pb2 as pb
from hg_iiwa.codec import Framing, decode_monitoring, encode_command, encode_monitoring
from hg_iiwa.messages import (
    ClientCommandMode,
    Command,
    IpoData,
    Monitoring,
    OverlayType,
    Quality,
    SessionState,
)
from hypothesis import given, settings
from hypothesis import strategies as st

uint32 = st.integers(0, 2**32 - 1)
joints = st.lists(st.floats(allow_nan=True, allow_infinity=True), min_size=7, max_size=7)


def _reference(cmd: Command, framing: Framing) -> bytes:
    """The command through the generated protobuf message (the oracle)."""
    return codec._encode_command_pb(cmd, framing)


@settings(max_examples=300, deadline=None)
@given(
    seq=uint32,
    ref=uint32,
    ident=uint32,
    q=st.none() | joints,
    tau=st.none() | joints,
    has_data=st.booleans(),
    framing=st.sampled_from(list(Framing)),
)
def test_the_direct_encoder_writes_the_bytes_protobuf_writes(
    seq, ref, ident, q, tau, has_data, framing
) -> None:
    cmd = Command(
        sequence=seq,
        reflected_sequence=ref,
        message_identifier=ident,
        q=None if q is None else np.array(q),
        tau=None if tau is None else tau,
        has_command_data=has_data,
    )
    assert encode_command(cmd, framing) == _reference(cmd, framing)


def test_the_encoder_comparison_can_fail() -> None:
    """Negative control: the oracle tells a different command (one counter off, one joint
    value off) from the encoded one."""
    q = np.linspace(-1.0, 1.0, 7)
    cmd = Command(sequence=7, reflected_sequence=300, q=q)
    off_by_one = Command(sequence=8, reflected_sequence=300, q=q)
    q2 = q.copy()
    q2[3] += 1e-12
    other_joint = Command(sequence=7, reflected_sequence=300, q=q2)
    for framing in Framing:
        assert encode_command(cmd, framing) != _reference(off_by_one, framing)
        assert encode_command(cmd, framing) != _reference(other_joint, framing)


def test_commands_the_direct_encoder_does_not_take_go_through_protobuf() -> None:
    wrench = Command(sequence=1, reflected_sequence=1, q=np.zeros(7), wrench=np.ones(6))
    io = Command(sequence=1, reflected_sequence=1, q=np.zeros(7), io=(("out", 1.0),))
    for cmd in (wrench, io):
        m = pb.FRICommandMessage()
        m.ParseFromString(encode_command(cmd, Framing.RAW))
        assert m.commandData.HasField("cartesianWrenchFeedForward") == (cmd.wrench is not None)
        assert len(m.commandData.writeIORequest) == len(cmd.io)
    with pytest.raises(ValueError, match="7 values"):
        encode_command(Command(sequence=1, reflected_sequence=1, q=np.zeros(6)), Framing.RAW)


def _monitoring(seq: int, with_torques: bool, ipo: bool) -> Monitoring:
    q = np.arange(7.0) + seq
    return Monitoring(
        sequence=seq,
        reflected_sequence=seq,
        session_state=SessionState.COMMANDING_ACTIVE,
        quality=Quality.EXCELLENT,
        send_period_ms=1,
        q_measured=q,
        tau_measured=q + 10.0 if with_torques else None,
        tau_external=q + 20.0 if with_torques else None,
        timestamp=(seq, 5),
        ipo=IpoData(q + 30.0, ClientCommandMode.POSITION, OverlayType.JOINT, 1.0) if ipo else None,
    )


def test_a_reused_message_leaves_nothing_of_the_previous_datagram() -> None:
    """A full message, then one without torques, ipo data or time stamp: the second decodes
    with those absent, as a new message would decode it."""
    full = encode_monitoring(_monitoring(1, True, True), Framing.RAW)
    bare = encode_monitoring(
        Monitoring(
            sequence=2,
            reflected_sequence=2,
            session_state=SessionState.MONITORING_WAIT,
            quality=Quality.GOOD,
        ),
        Framing.RAW,
    )
    decode_monitoring(full, Framing.RAW)
    got = decode_monitoring(bare, Framing.RAW)
    assert got.tau_measured is None and got.tau_external is None and got.ipo is None
    assert got.q_measured is None and got.timestamp is None and got.sequence == 2
    # Negative control: merging (parsing without clearing) into the same message would keep
    # the first datagram's fields; the decoder does not do that.
    m = pb.FRIMonitoringMessage()
    m.ParseFromString(full)
    m.MergeFromString(bare)
    assert m.monitorData.HasField("measuredTorque")


def test_decoded_arrays_are_the_message_values_and_independent() -> None:
    msg = _monitoring(3, True, True)
    a = decode_monitoring(encode_monitoring(msg, Framing.LENGTH_CRC32), Framing.LENGTH_CRC32)
    b = decode_monitoring(encode_monitoring(msg, Framing.LENGTH_CRC32), Framing.LENGTH_CRC32)
    for name in ("q_measured", "tau_measured", "tau_external"):
        np.testing.assert_array_equal(getattr(a, name), getattr(msg, name))
    np.testing.assert_array_equal(a.ipo.q_ipo, msg.ipo.q_ipo)
    assert a.q_commanded is None and a.tau_commanded is None
    a.q_measured[:] = -1.0  # a consumer that writes into its array touches nothing else
    np.testing.assert_array_equal(a.tau_measured, msg.tau_measured)
    np.testing.assert_array_equal(b.q_measured, msg.q_measured)


@pytest.mark.parametrize(
    "field,kind", [("tau_measured", "non-finite"), ("tau_external", "non-finite")]
)
def test_a_non_finite_joint_array_is_named(field: str, kind: str) -> None:
    msg = _monitoring(4, True, False)
    bad = getattr(msg, field).copy()
    bad[2] = np.nan
    import dataclasses

    datagram = encode_monitoring(dataclasses.replace(msg, **{field: bad}), Framing.RAW)
    with pytest.raises(codec.FriDecodeError) as err:
        decode_monitoring(datagram, Framing.RAW)
    assert err.value.kind == kind
    assert {"tau_measured": "measuredTorque", "tau_external": "externalTorque"}[field] in str(
        err.value
    )


def test_two_threads_decoding_at_once_each_get_their_own_message() -> None:
    datagrams = [
        encode_monitoring(_monitoring(i, i % 2 == 0, i % 3 == 0), Framing.RAW) for i in range(40)
    ]
    errors: list[str] = []

    def work() -> None:
        for _ in range(200):
            for i, d in enumerate(datagrams):
                m = decode_monitoring(d, Framing.RAW)
                if (
                    m.sequence != i
                    or m.q_measured[0] != float(i)
                    or ((m.tau_measured is None) != (i % 2 != 0))
                ):
                    errors.append(f"{i}: {m.sequence}")
                    return

    threads = [threading.Thread(target=work) for _ in range(3)]
    for t in threads:
        t.start()
    for t in threads:
        t.join()
    assert not errors


# ---- the garbage collector at idle moments ------------------------------------------------


class Cycle:
    def __init__(self) -> None:
        self.me = self


def test_idle_collection_collects_at_the_idle_call_and_restores_the_collector() -> None:
    thresholds = gc.get_threshold()
    assert realtime.collect_if_due() is None  # outside the block: nothing
    with realtime.idle_collection():
        assert gc.get_threshold()[2] == thresholds[2] * realtime.OLDEST_THRESHOLD_FACTOR
        gc.collect(0)  # start from an empty young generation
        for _ in range(thresholds[0] // 2 + 10):
            Cycle()
        assert gc.get_count()[0] >= thresholds[0] // 2
        assert realtime.collect_if_due() in (0, 1)
        assert gc.get_count()[0] < thresholds[0] // 2  # collected at the idle call
        assert realtime.collect_if_due() is None  # nothing due right after
        # Negative control: another thread (the keep-alive's) does not collect.
        for _ in range(thresholds[0] // 2 + 10):
            Cycle()
        seen: list[int | None] = []
        t = threading.Thread(target=lambda: seen.append(realtime.collect_if_due()))
        t.start()
        t.join()
        assert seen == [None]
    assert gc.get_threshold() == thresholds and gc.isenabled()
    assert realtime.collect_if_due() is None


def test_idle_collection_nests() -> None:
    thresholds = gc.get_threshold()
    with realtime.idle_collection():
        with realtime.idle_collection():
            pass
        assert gc.get_threshold()[2] == thresholds[2] * realtime.OLDEST_THRESHOLD_FACTOR
        assert realtime._idle_active
    assert gc.get_threshold() == thresholds and not realtime._idle_active
