"""The FRI client's hot path: decoded messages that own their arrays, decoding from several
threads, and the garbage collector at idle moments (hg_iiwa.codec, hg_iiwa.realtime)."""

from __future__ import annotations

import gc
import threading

import numpy as np
import pytest
from hg_iiwa import codec, realtime
from hg_iiwa.codec import Framing, decode_monitoring, encode_monitoring
from hg_iiwa.messages import (
    ClientCommandMode,
    IpoData,
    Monitoring,
    OverlayType,
    Quality,
    SessionState,
)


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
