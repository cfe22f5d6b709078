"""The FRI hot path without the generated classes: the usual monitoring message's bytes to a
:class:`~hg_iiwa.messages.Monitoring`, and the usual command's :class:`~hg_iiwa.messages.Command`
to bytes. Pure Python, :mod:`struct` and numpy; no sockets, no framing.

Why: at 1 ms the answer to every monitoring message has to be on its way within a few hundred
microseconds, and reading some forty fields through the generated classes (upb) plus building the
frozen messages took 60 µs of them on the control PC's class of machine; this module reads and
writes the same bytes in a few microseconds (docs/performance.md).

The reader is deliberately narrow: it understands the shapes the controller (and
``hg fri-sim``) actually send: every field at most once, in field-number order (as every protobuf
writer emits them), joint arrays of exactly 7 finite values, packed or unpacked, enum values the
schema knows, every required field present. For anything else (an unknown or repeated field, an
unexpected wire type, a value outside a closed enum, a missing required field, a length that runs
past its message, a non-finite joint value, ...) it returns None, and :mod:`hg_iiwa.codec` decodes
the datagram with the generated classes, which give today's value or today's
:class:`~hg_iiwa.codec.FriDecodeError`. So the reader never raises, never accepts what the
generated classes refuse, and never returns anything different from them
(tests/test_fri_wire.py). The writer likewise writes only the usual commands (header, and
joint positions, joint torques and a 6-value wrench) and returns None for the rest; its bytes are
``SerializeToString``'s (fields in field-number order, joint values unpacked, the wrench packed).
"""

from __future__ import annotations

import struct
from math import isfinite
from typing import Any

import numpy as np

from .messages import (
    COMMAND_ID,
    MONITORING_ID,
    N_JOINTS,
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

__all__ = ["read_monitoring", "write_command"]

_U32 = 0xFFFF_FFFF
_U64 = 0xFFFF_FFFF_FFFF_FFFF

#: Seven unpacked doubles: tag 0x09 (field 1, fixed64) before each, 63 bytes.
_UNPACKED = struct.Struct("<" + "xd" * N_JOINTS)
#: The same with the tags as arguments, for writing.
_UNPACKED_OUT = struct.Struct("<" + "Bd" * N_JOINTS)
_TAGS = b"\x09" * N_JOINTS
#: Seven packed doubles (after tag 0x0a and length 56).
_PACKED = struct.Struct(f"<{N_JOINTS}d")
_WRENCH = struct.Struct("<6d")
_DOUBLE = struct.Struct("<d")

#: One-byte varints 0 ... 127; two and three bytes.
_SMALL = tuple(bytes((v,)) for v in range(0x80))
_TWO = struct.Struct("BB")
_THREE = struct.Struct("BBB")


def _varint_bytes(value: int) -> bytes:
    """The protobuf varint of an unsigned ``value``."""
    if value < 0x80:
        return _SMALL[value]
    if value < 0x4000:
        return _TWO.pack(value & 0x7F | 0x80, value >> 7)
    if value < 0x200000:
        return _THREE.pack(value & 0x7F | 0x80, value >> 7 & 0x7F | 0x80, value >> 14)
    out = bytearray()
    while value >= 0x80:
        out.append((value & 0x7F) | 0x80)
        value >>= 7
    out.append(value)
    return bytes(out)


#: ``header`` up to the sequence counter: tag and messageIdentifier of either message.
_MONITORING_HEAD = b"\x08" + _varint_bytes(MONITORING_ID)
_COMMAND_HEAD = b"\x08" + _varint_bytes(COMMAND_ID)


def _varint(p: bytes, i: int) -> tuple[int, int]:
    """The varint at ``p[i]`` and the index after it; value -1 if it is longer than 10 bytes.

    Raises IndexError if it runs past the end of ``p`` (the reader's caller returns None).
    Unrolled for the counters' and time stamp's 1-5 bytes.
    """
    b = p[i]
    if b < 0x80:
        return b, i + 1
    value = b & 0x7F
    b = p[i + 1]
    if b < 0x80:
        return value | b << 7, i + 2
    value |= (b & 0x7F) << 7
    b = p[i + 2]
    if b < 0x80:
        return value | b << 14, i + 3
    value |= (b & 0x7F) << 14
    b = p[i + 3]
    if b < 0x80:
        return value | b << 21, i + 4
    value |= (b & 0x7F) << 21
    i += 4
    shift = 28
    while shift < 70:
        b = p[i]
        i += 1
        value |= (b & 0x7F) << shift
        if b < 0x80:
            return value, i
        shift += 7
    return -1, i


def _members(kind: Any) -> tuple[Any, ...]:
    members = tuple(kind)
    assert [int(m) for m in members] == list(range(len(members)))
    return members


_SESSION = _members(SessionState)
_QUALITY = _members(Quality)
_SAFETY = _members(SafetyState)
_OPERATION = _members(OperationMode)
_DRIVE = _members(DriveState)
_CONTROL = _members(ControlMode)
_CLIENT_MODE = _members(ClientCommandMode)
_OVERLAY = _members(OverlayType)
#: FriIOValue's ``type`` (BOOLEAN, DIGITAL, ANALOG) and ``direction`` (INPUT, OUTPUT) counts.
_IO_TYPES = 3
_IO_DIRECTIONS = 2


def _blocks() -> dict[bytes, tuple[Any, ...]]:
    """The checks of the usual joint arrays, all at once: unpacked JointValues fields (65 bytes
    each: tag, length 63, 7 x (0x09, double)) of monitorData (fields 1-5, ascending, consecutive)
    and of ipoData (field 1), the latter's 65 bytes appended to the former's.

    Keyed by the blocks' tag bytes (``\\xff`` for the ipoData block), each entry holds the masks
    that check the concatenated blocks as one little-endian integer ``x``, the arrays' shape and
    each row's slot (0-4 monitorData's fields, 5 ipoData's). The checks:
    ``x & mask == expected`` (tags, lengths, the 0x09 bytes) and
    ``((x & exponents) + ones) & carries == 0`` (every value finite: a double is finite unless its
    11 exponent bits are all set, and adding 1 at the lowest of them carries into the masked-out
    sign bit just then).
    """
    blocks = {}
    for chosen in range(1, 64):
        slots = [k for k in range(6) if chosen >> k & 1]
        mask = expected = exponents = ones = carries = 0
        for r, slot in enumerate(slots):
            base = 65 * r
            for offset, byte in ((0, 0x0A + 8 * slot if slot < 5 else 0x0A), (1, 63)):
                mask |= 0xFF << 8 * (base + offset)
                expected |= byte << 8 * (base + offset)
            for v in range(N_JOINTS):
                tag = base + 2 + 9 * v
                mask |= 0xFF << 8 * tag
                expected |= 0x09 << 8 * tag
                bit = 8 * (tag + 1)
                exponents |= 0x7FF << bit + 52
                ones |= 1 << bit + 52
                carries |= 1 << bit + 63
        key = bytes(0x0A + 8 * slot if slot < 5 else 0xFF for slot in slots)
        blocks[key] = (mask, expected, exponents, ones, carries, (len(slots), N_JOINTS),
                       None if len(slots) == 6 else tuple(slots))
    return blocks


_BLOCKS = _blocks()
_JOINT_TAGS = frozenset(b"\x0a\x12\x1a\x22\x2a")
_BLOCK_STRIDES = (65, 9)
_F8 = np.dtype("<f8")
_from_bytes = int.from_bytes
_ndarray = np.ndarray
_new = object.__new__
_set = object.__setattr__
_array = np.array


def _joints(p: bytes, i: int) -> tuple[Any, int]:
    """The JointValues submessage whose length is at ``p[i]``: (7 finite values, index after),
    or (None, i) unless it is 7 doubles, unpacked (63 bytes) or packed (58 bytes), all finite."""
    n = p[i]
    if n == 63:
        if p[i + 1:i + 64:9] != _TAGS:
            return None, i
        v = _UNPACKED.unpack_from(p, i + 1)
        i += 64
    elif n == 58 and p[i + 1] == 0x0A and p[i + 2] == 56:
        v = _PACKED.unpack_from(p, i + 3)
        i += 59
    else:
        return None, i
    # A sum is finite if every value is (a sum of huge values may overflow: check those singly).
    if not isfinite(sum(v)) and not all(map(isfinite, v)):
        return None, i
    return v, i


def _io(p: bytes, i: int, end: int) -> tuple[str, float] | None:
    """One FriIOValue in ``p[i:end]`` as (name, value), or None unless fields 1-3 (required) and
    optionally 4 and 5 come once each, in order, with values the schema knows."""
    if p[i] != 0x0A:
        return None
    n, i = _varint(p, i + 1)
    if n < 0 or i + n > end:
        return None
    name = p[i:i + n].decode("utf-8")
    i += n
    if p[i] != 0x10 or p[i + 1] >= _IO_TYPES or p[i + 2] != 0x18 or p[i + 3] >= _IO_DIRECTIONS:
        return None
    i += 4
    digital = 0
    if i < end and p[i] == 0x20:
        digital, i = _varint(p, i + 1)
        if not 0 <= digital <= _U64:
            return None
    value = float(digital)
    if i < end and p[i] == 0x29:
        (value,) = _DOUBLE.unpack_from(p, i + 1)
        i += 9
    return (name, value) if i == end else None


def read_monitoring(p: bytes) -> Monitoring | None:
    """The monitoring message in the protobuf bytes ``p``, or None if ``p`` is not of a shape this
    reader fully understands (then the generated classes decide: value or error). Never raises.

    A message of a layout seen before (:data:`_LAYOUTS`) is checked as one integer and only its
    counters, time stamp and doubles are read; any other is walked field by field (:func:`_read`),
    which remembers its layout for the next one.
    """
    try:
        layouts = _LAYOUTS.get(len(p))
        if layouts is not None:
            x = _from_bytes(p, "little")
            for layout in layouts:
                if x & layout[0] == layout[1]:
                    return _from_layout(p, x, layout)
        return _read(p)
    except (IndexError, struct.error, UnicodeDecodeError):
        return None


#: Layouts of recent messages by payload length (most recent first, at most 4 per length):
#: (mask, expected, exponents, ones, carries, counters, blocks, shape, rows, ipo row, tracking,
#: force, fields, ipo fields). A message whose bytes under ``mask`` equal ``expected`` has the very
#: bytes of the remembered one everywhere but in the values of its counters and time stamp
#: (varints of the same lengths) and of its doubles, so that every other field is the remembered
#: one's (``fields``, ``ipo fields``: the messages' dictionaries).
_LAYOUTS: dict[int, tuple[tuple[Any, ...], ...]] = {}
_MAX_LAYOUTS = 64


def _from_layout(p: bytes, x: int, layout: tuple[Any, ...]) -> Monitoring | None:
    """The message ``p`` (its bytes as the integer ``x``) of a remembered ``layout``, or None if
    one of its joint or force values is not finite."""
    (_, _, exponents, ones, carries, counters, blocks, shape, rows, ipo_row, tracking, force,
     fields, ipo_fields) = layout
    if ((x & exponents) + ones) & carries:
        return None
    d = fields.copy()
    seq_at, ref_at, sec_at, nsec_at = counters
    d["sequence"] = _varint(p, seq_at)[0]
    d["reflected_sequence"] = _varint(p, ref_at)[0]
    if sec_at:
        d["timestamp"] = (_varint(p, sec_at)[0], _varint(p, nsec_at)[0])
    if force:
        d["external_force"] = _array(_WRENCH.unpack_from(p, force))
    if shape:
        a, b, c = blocks
        data = p[a:b] if c < 0 else p[a:b] + p[c:c + 65] if a < b else p[c:c + 65]
        values = _ndarray(shape, _F8, data, 3, _BLOCK_STRIDES).copy()
        for r, name in rows:
            d[name] = values[r]
    if ipo_fields is not None:
        e = ipo_fields.copy()
        if ipo_row >= 0:
            e["q_ipo"] = values[ipo_row]
        if tracking:
            e["tracking_performance"] = _DOUBLE.unpack_from(p, tracking)[0]
        ipo = _new(IpoData)
        _set(ipo, "__dict__", e)
        d["ipo"] = ipo
    msg = _new(Monitoring)
    _set(msg, "__dict__", d)
    return msg


_ROW_NAMES = ("q_measured", "tau_measured", "q_commanded", "tau_commanded", "tau_external")


def _remember(p: bytes, msg: Monitoring, counters: tuple[int, ...], run: tuple[int, int, int],
              tags: bytes, tracking: int, force: int) -> None:
    """Keep the layout of ``p`` (walked into ``msg``) in :data:`_LAYOUTS` for the next message.

    ``counters``: where the varints of sequence, reflected sequence, seconds and nanoseconds
    start (0: no time stamp); ``run``: start and end of monitorData's unpacked joint arrays and
    the start of ipoData's (-1: none); ``tags``: their tags (as for :data:`_BLOCKS`);
    ``tracking``, ``force``: where trackingPerformance and externalForce's doubles start (0:
    none).
    """
    n = len(p)
    variable = 0  # the bits that may differ between messages of this layout
    for at in counters:
        if at:
            k = at
            while p[k] >= 0x80:
                variable |= 0x7F << 8 * k
                k += 1
            if k - at > 4:  # a uint32 in more than 5 bytes: the generated classes truncate it
                return
            # last byte: the value bits; of a fifth byte only those that stay below 2^32
            variable |= (0x0F if k - at == 4 else 0x7F) << 8 * k
    doubles = [tracking] if tracking else []
    exponents = ones = carries = 0
    checked = [force + 8 * v for v in range(6)] if force else []
    a, b, c = run
    starts = list(range(a, b, 65)) + ([c] if c >= 0 else [])
    checked += [start + 3 + 9 * v for start in starts for v in range(N_JOINTS)]
    for at in doubles + checked:
        variable |= (1 << 64) - 1 << 8 * at
    for at in checked:
        exponents |= 0x7FF << 8 * at + 52
        ones |= 1 << 8 * at + 52
        carries |= 1 << 8 * at + 63
    mask = ((1 << 8 * n) - 1) ^ variable
    fields = dict(msg.__dict__)
    ipo_fields = None if msg.ipo is None else dict(msg.ipo.__dict__)
    rows: tuple[tuple[int, str], ...] = ()
    ipo_row = -1
    blocks = _BLOCKS.get(tags)
    if blocks is not None:
        slots = blocks[6] or range(6)
        rows = tuple((r, _ROW_NAMES[slot]) for r, slot in enumerate(slots) if slot < 5)
        ipo_row = len(rows) if c >= 0 else -1
    shape = (len(starts), N_JOINTS) if starts else None
    layout = (mask, _from_bytes(p, "little") & mask, exponents, ones, carries, counters, run,
              shape, rows, ipo_row, tracking, force, fields, ipo_fields)
    if len(_LAYOUTS) >= _MAX_LAYOUTS:
        _LAYOUTS.clear()
    _LAYOUTS[n] = (layout, *_LAYOUTS.get(n, ())[:3])


def _read(p: bytes) -> Monitoring | None:  # noqa: C901 - one flat walk is the point
    n = len(p)
    # header (1): messageIdentifier, sequenceCounter, reflectedSequenceCounter, all required
    if p[0] != 0x0A or p[2:7] != _MONITORING_HEAD or p[7] != 0x10:
        return None
    end = 2 + p[1]
    seq, i = _varint(p, 8)
    if p[i] != 0x18:
        return None
    ref_at = i + 1
    ref, i = _varint(p, i + 1)
    if i != end or not (0 <= seq <= _U32 and 0 <= ref <= _U32):
        return None

    # robotInfo (2)
    safety = operation = control = None
    drives: tuple[DriveState, ...] = ()
    if p[i] == 0x12:
        end = i + 2 + p[i + 1]
        if p[i + 1] >= 0x80 or end > n:
            return None
        i += 2
        if i < end and p[i] == 0x08:  # numberOfJoints (int32): not kept
            v, i = _varint(p, i + 1)
            if not 0 <= v <= _U64:
                return None
        if i < end and p[i] == 0x10:
            v = p[i + 1]
            if v >= len(_SAFETY):
                return None
            safety = _SAFETY[v]
            i += 2
        if i < end and (p[i] == 0x28 or p[i] == 0x2A):
            states = []
            while i < end and (p[i] == 0x28 or p[i] == 0x2A):
                if p[i] == 0x28:
                    v = p[i + 1]
                    if v >= len(_DRIVE):
                        return None
                    states.append(_DRIVE[v])
                    i += 2
                else:
                    k = p[i + 1]
                    block = p[i + 2:i + 2 + k]
                    if k >= 0x80 or len(block) != k or (k and max(block) >= len(_DRIVE)):
                        return None
                    states.extend(_DRIVE[v] for v in block)
                    i += 2 + k
            drives = tuple(states)
        if i < end and p[i] == 0x30:
            v = p[i + 1]
            if v >= len(_OPERATION):
                return None
            operation = _OPERATION[v]
            i += 2
        if i < end and p[i] == 0x38:
            v = p[i + 1]
            if v >= len(_CONTROL):
                return None
            control = _CONTROL[v]
            i += 2
        if i != end:
            return None

    # monitorData (3)
    qm = tm = qc = tc = te = force = stamp = None
    io: tuple[tuple[str, float], ...] = ()
    run = tags = b""  # consecutive unpacked joint arrays, checked and copied with ipoData's
    run_at = run_end = ipo_at = -1
    sec_at = nsec_at = tracking_at = force_at = 0
    if p[i] == 0x1A:
        k, i = _varint(p, i + 1)
        end = i + k
        if k < 0 or end > n:
            return None
        if i < end and p[i + 1] == 63 and p[i] in _JOINT_TAGS:
            j = i + 65
            while j < end and p[j + 1] == 63 and p[j] in _JOINT_TAGS:
                j += 65
            if j > end:
                return None
            run = p[i:j]
            tags = p[i:j:65]
            run_at, run_end = i, j
            i = j
            if i < end and p[i] in _JOINT_TAGS:
                return None
        else:  # packed, or not the usual shape: one array at a time
            if i < end and p[i] == 0x0A:
                qm, i = _joints(p, i + 1)
                if qm is None:
                    return None
                qm = _array(qm)
            if i < end and p[i] == 0x12:
                tm, i = _joints(p, i + 1)
                if tm is None:
                    return None
                tm = _array(tm)
            if i < end and p[i] == 0x1A:
                qc, i = _joints(p, i + 1)
                if qc is None:
                    return None
                qc = _array(qc)
            if i < end and p[i] == 0x22:
                tc, i = _joints(p, i + 1)
                if tc is None:
                    return None
                tc = _array(tc)
            if i < end and p[i] == 0x2A:
                te, i = _joints(p, i + 1)
                if te is None:
                    return None
                te = _array(te)
        if i < end and p[i] == 0x32:  # externalForce: 6 packed doubles
            if p[i + 1] != 50 or p[i + 2] != 0x0A or p[i + 3] != 48:
                return None
            force_at = i + 4
            f = _WRENCH.unpack_from(p, i + 4)
            if not all(map(isfinite, f)):
                return None
            force = _array(f)
            i += 52
        if i < end and p[i] == 0x42:
            entries = []
            while i < end and p[i] == 0x42:
                k, i = _varint(p, i + 1)
                if k < 0 or i + k > end:
                    return None
                entry = _io(p, i, i + k)
                if entry is None:
                    return None
                entries.append(entry)
                i += k
            io = tuple(entries)
        if i < end and p[i] == 0x7A:  # timestamp: sec and nanosec, both required
            stop = i + 2 + p[i + 1]
            if p[i + 1] >= 0x80 or p[i + 2] != 0x08:
                return None
            sec_at = i + 3
            sec, i = _varint(p, i + 3)
            if p[i] != 0x10:
                return None
            nsec_at = i + 1
            nsec, i = _varint(p, i + 1)
            if i != stop or not (0 <= sec <= _U32 and 0 <= nsec <= _U32):
                return None
            stamp = (sec, nsec)
        if i != end:
            return None

    # connectionInfo (4): sessionState and quality required
    if p[i] != 0x22 or p[i + 2] != 0x08 or p[i + 4] != 0x10:
        return None
    end = i + 2 + p[i + 1]
    state = p[i + 3]
    quality = p[i + 5]
    if p[i + 1] >= 0x80 or state >= len(_SESSION) or quality >= len(_QUALITY):
        return None
    i += 6
    period = multiplier = None
    if i < end and p[i] == 0x18:
        period, i = _varint(p, i + 1)
        if not 0 <= period <= _U32:
            return None
    if i < end and p[i] == 0x20:
        multiplier, i = _varint(p, i + 1)
        if not 0 <= multiplier <= _U32:
            return None
    if i != end:
        return None

    # ipoData (5)
    ipo = qi = None
    if i < n and p[i] == 0x2A:
        end = i + 2 + p[i + 1]
        if p[i + 1] >= 0x80 or end > n:
            return None
        i += 2
        mode = overlay = tracking = None
        if i < end and p[i] == 0x0A:
            if p[i + 1] == 63:
                ipo_at = i
                run += p[i:i + 65]
                tags += b"\xff"
                i += 65
            else:
                qi, i = _joints(p, i + 1)
                if qi is None:
                    return None
                qi = _array(qi)
        if i < end and p[i] == 0x50:
            v = p[i + 1]
            if v >= len(_CLIENT_MODE):
                return None
            mode = _CLIENT_MODE[v]
            i += 2
        if i < end and p[i] == 0x58:
            v = p[i + 1]
            if v >= len(_OVERLAY):
                return None
            overlay = _OVERLAY[v]
            i += 2
        if i < end and p[i] == 0x61:
            tracking_at = i + 1
            (tracking,) = _DOUBLE.unpack_from(p, i + 1)
            i += 9
        if i != end:
            return None
        ipo = _new(IpoData)
    if i != n:
        return None

    if run:
        # all unpacked joint arrays: one integer checks them, one copy makes them
        blocks = _BLOCKS.get(tags)
        if blocks is None or len(run) != 65 * len(tags):
            return None
        x = _from_bytes(run, "little")
        if x & blocks[0] != blocks[1] or ((x & blocks[2]) + blocks[3]) & blocks[4]:
            return None
        rows = _ndarray(blocks[5], _F8, run, 3, _BLOCK_STRIDES).copy()
        slots = blocks[6]
        if slots is None:
            qm, tm, qc, tc, te, qi = rows[0], rows[1], rows[2], rows[3], rows[4], rows[5]
        else:
            arrays: list[Any] = [qm, tm, qc, tc, te, qi]
            for r, slot in enumerate(slots):
                arrays[slot] = rows[r]
            qm, tm, qc, tc, te, qi = arrays
    if ipo is not None:
        _set(ipo, "__dict__", {"q_ipo": qi, "client_command_mode": mode, "overlay_type": overlay,
                               "tracking_performance": tracking})

    # The frozen dataclass's __init__ sets its 20 fields one object.__setattr__ at a time; the
    # same fields in one dictionary make the same (still frozen) message, several times faster.
    msg = _new(Monitoring)
    _set(msg, "__dict__", {
        "sequence": seq,
        "reflected_sequence": ref,
        "session_state": _SESSION[state],
        "quality": _QUALITY[quality],
        "send_period_ms": period,
        "receive_multiplier": multiplier,
        "safety_state": safety,
        "operation_mode": operation,
        "control_mode": control,
        "drive_states": drives,
        "q_measured": qm,
        "tau_measured": tm,
        "q_commanded": qc,
        "tau_commanded": tc,
        "tau_external": te,
        "external_force": force,
        "timestamp": stamp,
        "ipo": ipo,
        "message_identifier": MONITORING_ID,
        "io": io,
    })
    packed = qi is not None and ipo_at < 0 or run_at < 0 and (
        qm is not None or tm is not None or qc is not None or tc is not None or te is not None)
    if not packed:  # the usual shape: read the next message of this layout at once
        _remember(p, msg, (8, ref_at, sec_at, nsec_at), (run_at, run_end, ipo_at), tags,
                  tracking_at, force_at)
    return msg


def _joint_bytes(values: Any, head: bytes) -> bytes | None:
    """``head`` and 7 unpacked doubles (tag 0x09 each), or None unless ``values`` has shape (7,)."""
    a = _asarray(values, dtype=float)
    if a.shape != _JOINT_SHAPE:
        return None
    q0, q1, q2, q3, q4, q5, q6 = a.tolist()
    return head + _UNPACKED_OUT.pack(9, q0, 9, q1, 9, q2, 9, q3, 9, q4, 9, q5, 9, q6)


_asarray = np.asarray
_JOINT_SHAPE = (N_JOINTS,)


def write_command(cmd: Command) -> bytes | None:
    """The protobuf bytes of ``cmd`` (equal to the generated classes' ``SerializeToString``), or
    None unless it is the usual shape: uint32 counters, no I/O, joint arrays of shape (7,) and a
    wrench of shape (6,) (then the generated classes write it, or raise their error)."""
    try:
        return _write(cmd)
    except (TypeError, ValueError, OverflowError):
        return None


def _write(cmd: Command) -> bytes | None:
    seq = cmd.sequence
    ref = cmd.reflected_sequence
    mid = cmd.message_identifier
    if (cmd.io or type(seq) is not int or type(ref) is not int or type(mid) is not int
            or not (0 <= seq <= _U32 and 0 <= ref <= _U32 and 0 <= mid <= _U32)):
        return None
    seq_bytes = _varint_bytes(seq)
    ref_bytes = _varint_bytes(ref)
    head = _COMMAND_HEAD if mid == COMMAND_ID else b"\x08" + _varint_bytes(mid)
    size = _SMALL[len(head) + len(seq_bytes) + len(ref_bytes) + 2]
    q, tau, wrench = cmd.q, cmd.tau, cmd.wrench
    if tau is None and wrench is None:
        if q is None:
            data = b"\x12\x00" if cmd.has_command_data else b""
        else:
            data = _joint_bytes(q, b"\x12\x41\x0a\x3f")  # commandData: jointPosition only
            if data is None:
                return None
        return b"".join((b"\x0a", size, head, b"\x10", seq_bytes, b"\x18", ref_bytes, data))
    jq = jt = jw = b""
    if q is not None:
        jq = _joint_bytes(q, b"\x0a\x3f")
    if tau is not None:
        jt = _joint_bytes(tau, b"\x1a\x3f")
    if wrench is not None:
        w = np.asarray(wrench, dtype=float)
        if w.shape != (6,):
            return None
        jw = b"\x12\x32\x0a\x30" + _WRENCH.pack(*w.tolist())
    if jq is None or jt is None:
        return None
    data = b"".join((jq, jw, jt))
    return b"".join((b"\x0a", size, head, b"\x10", seq_bytes, b"\x18", ref_bytes, b"\x12",
                     _varint_bytes(len(data)), data))
