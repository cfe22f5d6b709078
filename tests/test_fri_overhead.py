"""The FRI driver's faster per-cycle forms against the forms they replaced, on random inputs.

Each test compares the new form with a copy of the old one and has a negative control: a
deliberately wrong variant that the same comparison catches, so that a comparison that
always agrees would fail.
"""

from __future__ import annotations

import dataclasses

import numpy as np
import pytest
from hg_iiwa.codec import Framing, encode_command
from hg_iiwa.guard import TargetGuard
from hg_iiwa.latency import LatencyHistogram
from hg_iiwa.messages import Command, Monitoring, Quality, SessionState
from hg_iiwa.session import Reaction, _command, _reaction
from hg_iiwa.state import StateReader
from hypothesis import given, settings
from hypothesis import strategies as st

N = 7
Q_MIN = np.deg2rad([-169.0, -119.0, -169.0, -119.0, -169.0, -119.0, -174.0])
Q_MAX = -Q_MIN
QDOT_MAX = np.deg2rad([98.0, 98.0, 100.0, 130.0, 140.0, 180.0, 180.0])
GUARD = TargetGuard(tuple(f"A{i + 1}" for i in range(N)), Q_MIN, Q_MAX, QDOT_MAX, 1.0)


def _old_check(g: TargetGuard, q: np.ndarray, last: np.ndarray | None, dt: float) -> str | None:
    """TargetGuard.check as it was: numpy on the 7 values."""
    q = np.asarray(q, dtype=float)
    if q.shape != (g.n_joints,) or not np.isfinite(q).all():
        return (f"joint command must be {g.n_joints} finite values [rad], "
                f"got {q.tolist()}")
    in_range = (q >= g.q_min).all() and (q <= g.q_max).all()
    if in_range and (last is None or (np.abs(q - last) <= g.qdot_max * dt).all()):
        return None
    return "refused"


def _strict_check(g: TargetGuard, q: np.ndarray, last: np.ndarray | None,
                  dt: float) -> str | None:
    """A wrong variant (strict bounds) for the negative control."""
    ok = np.isfinite(q).all() and (q > g.q_min).all() and (q < g.q_max).all()
    return None if ok and q.shape == (N,) else "refused"


# values near and on the bounds, special floats, and the last target near q
_edge = st.sampled_from([*Q_MIN.tolist(), *Q_MAX.tolist(), 0.0, -0.0, np.inf, -np.inf, np.nan,
                         np.nextafter(Q_MAX[0], np.inf), 3.2, -3.2])
_value = st.one_of(st.floats(-3.5, 3.5), _edge)
_q = st.lists(_value, min_size=N, max_size=N).map(np.array)


def _agree(check, q: np.ndarray, last: np.ndarray | None, dt: float) -> bool:
    new = GUARD.check(q, last, dt)
    old = check(GUARD, q, last, dt)
    return (new is None) == (old is None)


@settings(max_examples=400, deadline=None)
@given(q=_q, step=st.lists(st.floats(-0.02, 0.02), min_size=N, max_size=N).map(np.array),
       with_last=st.booleans(), dt=st.sampled_from([0.001, 0.005, 0.002, 1e-9]))
def test_guard_passes_exactly_what_the_numpy_form_passes(q: np.ndarray, step: np.ndarray,
                                                         with_last: bool, dt: float) -> None:
    last = q + step if with_last else None
    assert _agree(_old_check, q, last, dt)
    if GUARD.check(q, last, dt) is not None:  # the reason is the numpy form's, unchanged
        assert GUARD.check(q, last, dt) == GUARD._reason(np.asarray(q, float), last, dt)


@pytest.mark.parametrize("q", [np.zeros(6), np.zeros(8), np.zeros((7, 1)), np.zeros((1, 7)),
                               np.zeros(()), [0.0] * 7])
def test_guard_on_other_shapes_is_the_numpy_form(q) -> None:
    assert GUARD.check(q, None, 0.001) == _old_check(GUARD, q, None, 0.001)
    assert GUARD.check(q, np.zeros(7), 0.001) == _old_check(GUARD, q, np.zeros(7), 0.001)


def test_guard_negative_control_a_strict_bound_is_caught() -> None:
    q = np.zeros(N)
    q[0] = Q_MAX[0]  # on the bound: passes, the strict variant refuses
    assert not _agree(_strict_check, q, None, 0.001)
    assert _agree(_old_check, q, None, 0.001)


def test_guard_speed_cache_follows_the_period() -> None:
    q, last = np.zeros(N), np.zeros(N)
    q[3] = 0.9 * QDOT_MAX[3] * 0.005
    assert GUARD.check(q, last, 0.005) is None
    assert GUARD.check(q, last, 0.001) is not None  # too fast in a shorter period
    assert GUARD.check(q, last, 0.005) is None


_FIELDS = st.fixed_dictionaries({
    "message": st.none(), "previous": st.sampled_from(SessionState),
    "state": st.sampled_from(SessionState), "due": st.booleans(), "stale": st.booleans(),
    "refusal": st.one_of(st.none(), st.text(max_size=5)),
    "rejected": st.sampled_from([None, "stale", "replayed", "out_of_window"])})


def _same(a: object, b: object) -> bool:
    return type(a) is type(b) and all(
        getattr(a, f.name) is getattr(b, f.name) for f in dataclasses.fields(a))


@given(fields=_FIELDS)
def test_reaction_is_the_dataclass(fields: dict) -> None:
    fast = _reaction(**fields)
    assert _same(fast, Reaction(**fields))
    assert fast.changed == Reaction(**fields).changed
    assert fast.wants_command == Reaction(**fields).wants_command
    assert repr(fast) == repr(Reaction(**fields))
    with pytest.raises(dataclasses.FrozenInstanceError):
        fast.due = not fast.due  # type: ignore[misc]
    # negative control: a reaction with one field changed is told apart
    assert not _same(fast, Reaction(**{**fields, "due": not fields["due"]}))


@given(seq=st.integers(0, 2**32 - 1), ref=st.integers(0, 2**32 - 1), with_q=st.booleans(),
       io=st.sampled_from([(), (("stop", 1.0),)]))
def test_command_is_the_dataclass_and_encodes_the_same(seq: int, ref: int, with_q: bool,
                                                       io: tuple) -> None:
    q = np.linspace(-1.0, 1.0, N) if with_q else None
    fast = _command(seq, ref, q, q is not None, io)
    slow = Command(sequence=seq, reflected_sequence=ref, q=q, has_command_data=q is not None,
                   io=io)
    assert _same(fast, slow) and repr(fast) == repr(slow)
    assert encode_command(fast, Framing.RAW) == encode_command(slow, Framing.RAW)
    # negative control: another counter gives other bytes
    other = Command(sequence=(seq + 1) % 2**32, reflected_sequence=ref, q=q,
                    has_command_data=q is not None, io=io)
    assert encode_command(fast, Framing.RAW) != encode_command(other, Framing.RAW)


_arr = st.one_of(st.none(), st.lists(st.floats(allow_nan=True), min_size=N, max_size=N)
                 .map(np.array))


def _old_torques(sign: float, msg: Monitoring) -> tuple[np.ndarray, ...]:
    zeros = np.zeros(N)
    return (msg.q_measured.copy() if msg.q_measured is not None else zeros,
            sign * (msg.tau_measured if msg.tau_measured is not None else zeros),
            sign * (msg.tau_external if msg.tau_external is not None else zeros))


def _equal(a: np.ndarray, b: np.ndarray) -> bool:
    return (a.dtype == b.dtype and a.shape == b.shape
            and np.array_equal(a, b, equal_nan=True)
            and np.array_equal(np.signbit(a), np.signbit(b)))


@given(q=_arr, tau=_arr, ext=_arr, sign=st.sampled_from([1, -1]))
def test_state_torques_are_the_old_ones(q, tau, ext, sign: int) -> None:
    msg = Monitoring(sequence=1, reflected_sequence=0, session_state=SessionState.MONITORING_WAIT,
                     quality=Quality.EXCELLENT, q_measured=q, tau_measured=tau, tau_external=ext)
    s = StateReader(N, sign, None).state(msg, 0.001)
    old = _old_torques(float(sign), msg)
    new = (s.q, s.tau_measured, s.tau_external)
    assert all(_equal(a, b) for a, b in zip(new, old, strict=True))
    for given_array, returned in zip((q, tau, ext), new, strict=True):  # never the message's
        assert returned is not given_array
    # negative control: the other sign is told apart (unless every torque is zero or NaN)
    flipped = _old_torques(-float(sign), msg)
    if any(np.any(np.abs(a) > 0) for a in old[1:]):
        assert not all(_equal(a, b) for a, b in zip(new, flipped, strict=True))


def _old_add(h: LatencyHistogram, bins: np.ndarray, seconds: float) -> None:
    """LatencyHistogram.add as it was, on a numpy array of its own."""
    i = int(seconds / h.resolution_s) if seconds > 0.0 else 0
    bins[i if i < h._last else h._last] += 1


@given(durations=st.lists(st.one_of(st.floats(-1e-3, 0.2), st.sampled_from([0.0, 1e-6, 0.1])),
                          max_size=50))
def test_latency_counts_are_the_numpy_increments(durations: list[float]) -> None:
    h = LatencyHistogram()
    bins = np.zeros_like(h._bins)
    for d in durations:
        h.add(d)
        _old_add(h, bins, d)
    assert np.array_equal(h._bins, bins) and h.count == len(durations)
    assert h.count_above(50e-6) == int(bins[min(int(50e-6 / 1e-6) + 1, h._last):].sum())
    # negative control: one more count is told apart
    h.add(durations[0] if durations else 1e-6)
    assert not np.array_equal(h._bins, bins)
