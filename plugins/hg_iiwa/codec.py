"""FRI datagrams: bytes <-> :mod:`hg_iiwa.messages`, both framings. No sockets, no clocks.

Framing (docs/fri.md, "Wire format"):

- ``RAW`` (controllers 1.x and 2.5): the datagram is the protobuf message.
- ``LENGTH_CRC32`` (2.7): 4-byte little-endian length N, the N protobuf bytes, then the 4-byte
  little-endian CRC-32 of those N bytes (the reflected CRC-32 of :func:`zlib.crc32`).

The framing follows from the controller's FRI version (:func:`framing_for`) or is detected
from a datagram (:func:`sniff_framing`: a length prefix that matches and a CRC that agrees).

Joint arrays are written unpacked (one tag per value, like the controller's own client) and
read packed or unpacked; decoding checks that every joint array has exactly 7 finite values.
Every way a datagram can be wrong raises :class:`FriDecodeError` with a ``kind`` to count.

The hot path (:func:`decode_monitoring`, :func:`encode_command`) first tries
:mod:`hg_iiwa.wire`, a reader and writer of the usual messages' bytes that takes a few
microseconds instead of the generated classes' 60; whatever it does not fully understand goes
through the generated classes (:func:`decode_monitoring_pb`, :func:`encode_command_pb`), so that
values and errors are theirs.
"""

from __future__ import annotations

import math
import struct
import zlib
from enum import IntEnum, StrEnum
from typing import Any

import numpy as np
from google.protobuf.message import DecodeError

from hgcli.api import HgError

from . import fri_pb2 as pb
from .messages import (
    COMMAND_ID,
    MAX_DATAGRAM,
    MONITORING_ID,
    N_JOINTS,
    Array,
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
from .wire import read_monitoring, write_command

__all__ = [
    "FRI_VERSIONS",
    "Framing",
    "FriDecodeError",
    "decode_command",
    "decode_monitoring",
    "decode_monitoring_pb",
    "encode_command",
    "encode_command_pb",
    "encode_monitoring",
    "frame",
    "framing_for",
    "sniff_framing",
    "unframe",
]

#: Controller versions whose schema this codec speaks.
FRI_VERSIONS = ("1.11", "1.14", "1.15", "1.16", "2.5", "2.7")

_LENGTH = struct.Struct("<I")
_OVERHEAD = 2 * _LENGTH.size
#: Largest protobuf payload of a length + CRC-32 framed datagram [bytes].
MAX_FRAMED_PAYLOAD = MAX_DATAGRAM - _OVERHEAD


class Framing(StrEnum):
    """How one datagram carries one protobuf message."""

    RAW = "raw"
    LENGTH_CRC32 = "length-crc32"


class FriDecodeError(HgError):
    """A datagram is not a valid FRI message.

    Attributes:
        kind: what is wrong, for counting: ``oversized``, ``truncated``, ``checksum``,
            ``malformed``, ``incomplete`` (a required field is missing), ``identifier``,
            ``joint-array`` (not 7 values) or ``non-finite``.
    """

    def __init__(self, kind: str, detail: str) -> None:
        self.kind = kind
        super().__init__(f"{kind} FRI datagram: {detail}")


_RAW = Framing.RAW


def framing_for(version: str) -> Framing:
    """The framing a controller of FRI ``version`` (one of :data:`FRI_VERSIONS`) uses."""
    if version not in FRI_VERSIONS:
        raise ValueError(f"unknown FRI version {version!r}; known: {', '.join(FRI_VERSIONS)}")
    return Framing.LENGTH_CRC32 if version == "2.7" else Framing.RAW


def frame(payload: bytes, framing: Framing) -> bytes:
    """Wrap one serialized protobuf message into a datagram."""
    if framing is Framing.RAW:
        return payload
    return _LENGTH.pack(len(payload)) + payload + _LENGTH.pack(zlib.crc32(payload))


def _framed_payload(datagram: bytes) -> bytes | None:
    """The payload if ``datagram`` is a consistent length + CRC-32 frame, else None."""
    if len(datagram) < _OVERHEAD:
        return None
    (n,) = _LENGTH.unpack_from(datagram, 0)
    if n != len(datagram) - _OVERHEAD:
        return None
    payload = datagram[_LENGTH.size:_LENGTH.size + n]
    (crc,) = _LENGTH.unpack_from(datagram, _LENGTH.size + n)
    return payload if zlib.crc32(payload) == crc else None


def sniff_framing(datagram: bytes) -> Framing:
    """``LENGTH_CRC32`` if the datagram is a consistent frame (length and CRC agree), else RAW.

    A raw message passes as a frame only if its first 4 bytes equal its length minus 8 and its
    last 4 bytes the CRC-32 of the rest: a chance of about 2^-32.
    """
    return Framing.RAW if _framed_payload(datagram) is None else Framing.LENGTH_CRC32


def unframe(datagram: bytes, framing: Framing) -> bytes:
    """The protobuf bytes of a datagram.

    Raises:
        FriDecodeError: oversized, truncated (length prefix larger than the datagram) or
            a CRC-32 mismatch.
    """
    if len(datagram) > MAX_DATAGRAM:
        raise FriDecodeError("oversized", f"{len(datagram)} bytes > {MAX_DATAGRAM}")
    if framing is Framing.RAW:
        return datagram
    if len(datagram) < _OVERHEAD:
        raise FriDecodeError("truncated", f"{len(datagram)} bytes, a frame has at least 8")
    (n,) = _LENGTH.unpack_from(datagram, 0)
    if n > len(datagram) - _OVERHEAD:
        raise FriDecodeError("truncated", f"length prefix {n} > {len(datagram) - _OVERHEAD} "
                                          "payload bytes received")
    if n < len(datagram) - _OVERHEAD:
        raise FriDecodeError("malformed", f"length prefix {n} < {len(datagram) - _OVERHEAD} "
                                          "payload bytes received")
    payload = datagram[_LENGTH.size:_LENGTH.size + n]
    (crc,) = _LENGTH.unpack_from(datagram, _LENGTH.size + n)
    if zlib.crc32(payload) != crc:
        raise FriDecodeError("checksum", f"CRC-32 {crc:#010x} != {zlib.crc32(payload):#010x}")
    return payload


# ---- protobuf <-> typed ----------------------------------------------------------------------

def _parse(message: Any, datagram: bytes, framing: Framing) -> Any:
    return _parse_payload(message, unframe(datagram, framing))


def _parse_payload(message: Any, payload: bytes) -> Any:
    try:
        message.ParseFromString(payload)
    except DecodeError as err:
        raise FriDecodeError("malformed", str(err) or "not a protobuf message") from err
    if not message.IsInitialized():
        missing = ", ".join(message.FindInitializationErrors()) or "?"
        raise FriDecodeError("incomplete", f"missing required field(s): {missing}")
    return message


def _serialize(message: Any, framing: Framing) -> bytes:
    payload = message.SerializeToString()
    limit = MAX_DATAGRAM if framing is Framing.RAW else MAX_FRAMED_PAYLOAD
    if len(payload) > limit:
        raise ValueError(f"FRI message of {len(payload)} bytes exceeds {limit}")
    return frame(payload, framing)


def _joints(values: Any, name: str) -> Array:
    v = values[:]  # a list of floats: much faster to check and convert than the container
    if len(v) != N_JOINTS:
        raise FriDecodeError("joint-array", f"{name} has {len(v)} values, expected 7")
    if not all(map(math.isfinite, v)):
        raise FriDecodeError("non-finite", f"{name} = {v}")
    return np.array(v)


def _optional_joints(parent: Any, field: str) -> Array | None:
    return _joints(getattr(parent, field).value, field) if parent.HasField(field) else None


def _put_joints(target: Any, values: Array, name: str) -> None:
    a = np.asarray(values, dtype=float)
    if a.shape != (N_JOINTS,):
        raise ValueError(f"{name} must have 7 values, got shape {a.shape}")
    target.value.extend(a.tolist())


def _members(kind: type[IntEnum]) -> tuple[Any, ...]:
    """The members of an enum with values 0 ... n-1, indexable by value (faster than calls)."""
    members = tuple(kind)
    assert [int(m) for m in members] == list(range(len(members)))
    return members


_ENUMS: dict[type[IntEnum], tuple[Any, ...]] = {kind: _members(kind) for kind in (
    SessionState, Quality, SafetyState, OperationMode, DriveState, ControlMode,
    ClientCommandMode, OverlayType)}


def _put_enum(parent: Any, field: str, value: IntEnum) -> None:
    setattr(parent, field, int(value))  # the generated stub types enum fields as wrappers


def _enum(kind: type[IntEnum], parent: Any, field: str) -> Any:
    # proto2 enums are closed: a value the schema does not know leaves the field unset.
    return _ENUMS[kind][getattr(parent, field)] if parent.HasField(field) else None


def decode_monitoring(datagram: bytes, framing: Framing) -> Monitoring:
    """A monitoring message from one datagram: :func:`hg_iiwa.wire.read_monitoring` if it
    understands the bytes, else the generated classes (the same value or error either way).

    Raises:
        FriDecodeError: the datagram is not a valid monitoring message.
    """
    payload = (datagram if framing is _RAW and len(datagram) <= MAX_DATAGRAM
               else unframe(datagram, framing))
    msg = read_monitoring(payload)
    return _monitoring_from_pb(payload) if msg is None else msg


def decode_monitoring_pb(datagram: bytes, framing: Framing) -> Monitoring:
    """:func:`decode_monitoring` through the generated classes only: the reference.

    Raises:
        FriDecodeError: the datagram is not a valid monitoring message.
    """
    return _monitoring_from_pb(unframe(datagram, framing))


def _monitoring_from_pb(payload: bytes) -> Monitoring:
    m = _parse_payload(pb.FRIMonitoringMessage(), payload)
    h = m.header
    if h.messageIdentifier != MONITORING_ID:
        raise FriDecodeError("identifier", f"messageIdentifier {h.messageIdentifier:#x}, "
                                           f"expected {MONITORING_ID:#x} (monitoring)")
    if not m.HasField("connectionInfo"):
        raise FriDecodeError("incomplete", "no connectionInfo")
    ci = m.connectionInfo
    ri = m.robotInfo
    md = m.monitorData
    ipo = None
    if m.HasField("ipoData"):
        d = m.ipoData
        ipo = IpoData(
            q_ipo=_optional_joints(d, "jointPosition"),
            client_command_mode=_enum(ClientCommandMode, d, "clientCommandMode"),
            overlay_type=_enum(OverlayType, d, "overlayType"),
            tracking_performance=(d.trackingPerformance if d.HasField("trackingPerformance")
                                  else None),
        )
    force = None
    if md.HasField("externalForce"):
        force = np.array(md.externalForce.element, dtype=float)
        if force.shape != (6,) or not np.all(np.isfinite(force)):
            raise FriDecodeError("malformed", f"externalForce = {force.tolist()}")
    return Monitoring(
        sequence=h.sequenceCounter,
        reflected_sequence=h.reflectedSequenceCounter,
        session_state=_ENUMS[SessionState][ci.sessionState],
        quality=_ENUMS[Quality][ci.quality],
        send_period_ms=ci.sendPeriod if ci.HasField("sendPeriod") else None,
        receive_multiplier=ci.receiveMultiplier if ci.HasField("receiveMultiplier") else None,
        safety_state=_enum(SafetyState, ri, "safetyState"),
        operation_mode=_enum(OperationMode, ri, "operationMode"),
        control_mode=_enum(ControlMode, ri, "controlMode"),
        drive_states=tuple(_ENUMS[DriveState][s] for s in ri.driveState),
        q_measured=_optional_joints(md, "measuredJointPosition"),
        tau_measured=_optional_joints(md, "measuredTorque"),
        q_commanded=_optional_joints(md, "commandedJointPosition"),
        tau_commanded=_optional_joints(md, "commandedTorque"),
        tau_external=_optional_joints(md, "externalTorque"),
        external_force=force,
        timestamp=((md.timestamp.sec, md.timestamp.nanosec) if md.HasField("timestamp")
                   else None),
        ipo=ipo,
        message_identifier=h.messageIdentifier,
        io=tuple((v.name, float(v.analogValue) if v.HasField("analogValue")
                  else float(v.digitalValue)) for v in md.readIORequest),
    )


def encode_monitoring(msg: Monitoring, framing: Framing) -> bytes:
    """One datagram carrying ``msg`` (fields that are None are left out)."""
    m = pb.FRIMonitoringMessage()
    m.header.messageIdentifier = msg.message_identifier
    m.header.sequenceCounter = msg.sequence
    m.header.reflectedSequenceCounter = msg.reflected_sequence
    ci = m.connectionInfo
    _put_enum(ci, "sessionState", msg.session_state)
    _put_enum(ci, "quality", msg.quality)
    if msg.send_period_ms is not None:
        ci.sendPeriod = msg.send_period_ms
    if msg.receive_multiplier is not None:
        ci.receiveMultiplier = msg.receive_multiplier
    ri = m.robotInfo
    ri.numberOfJoints = N_JOINTS
    if msg.safety_state is not None:
        _put_enum(ri, "safetyState", msg.safety_state)
    if msg.operation_mode is not None:
        _put_enum(ri, "operationMode", msg.operation_mode)
    if msg.control_mode is not None:
        _put_enum(ri, "controlMode", msg.control_mode)
    ri.driveState.extend(int(s) for s in msg.drive_states)
    md = m.monitorData
    for field, values in (("measuredJointPosition", msg.q_measured),
                          ("measuredTorque", msg.tau_measured),
                          ("commandedJointPosition", msg.q_commanded),
                          ("commandedTorque", msg.tau_commanded),
                          ("externalTorque", msg.tau_external)):
        if values is not None:
            _put_joints(getattr(md, field), values, field)
    if msg.external_force is not None:
        md.externalForce.element.extend(np.asarray(msg.external_force, dtype=float).tolist())
    if msg.timestamp is not None:
        md.timestamp.sec, md.timestamp.nanosec = msg.timestamp
    for name, value in msg.io:
        io = md.readIORequest.add()
        io.name = name
        io.type = pb.BOOLEAN
        io.direction = pb.INPUT
        io.digitalValue = int(value)
    if msg.ipo is not None:
        d = m.ipoData
        d.SetInParent()
        if msg.ipo.q_ipo is not None:
            _put_joints(d.jointPosition, msg.ipo.q_ipo, "ipoData.jointPosition")
        if msg.ipo.client_command_mode is not None:
            _put_enum(d, "clientCommandMode", msg.ipo.client_command_mode)
        if msg.ipo.overlay_type is not None:
            _put_enum(d, "overlayType", msg.ipo.overlay_type)
        if msg.ipo.tracking_performance is not None:
            d.trackingPerformance = msg.ipo.tracking_performance
    return _serialize(m, framing)


def decode_command(datagram: bytes, framing: Framing) -> Command:
    """A command message from one datagram (the controller's side).

    Raises:
        FriDecodeError: the datagram is not a valid command message.
    """
    m = _parse(pb.FRICommandMessage(), datagram, framing)
    h = m.header
    if h.messageIdentifier != COMMAND_ID:
        raise FriDecodeError("identifier", f"messageIdentifier {h.messageIdentifier:#x}, "
                                           f"expected {COMMAND_ID:#x} (command)")
    cd = m.commandData
    wrench = None
    if cd.HasField("cartesianWrenchFeedForward"):
        wrench = np.array(cd.cartesianWrenchFeedForward.element, dtype=float)
        if wrench.shape != (6,) or not np.all(np.isfinite(wrench)):
            raise FriDecodeError("malformed", f"cartesianWrenchFeedForward = {wrench.tolist()}")
    return Command(
        sequence=h.sequenceCounter,
        reflected_sequence=h.reflectedSequenceCounter,
        q=_optional_joints(cd, "jointPosition"),
        tau=_optional_joints(cd, "jointTorque"),
        wrench=wrench,
        has_command_data=m.HasField("commandData"),
        message_identifier=h.messageIdentifier,
        io=tuple((v.name, float(v.analogValue) if v.HasField("analogValue")
                  else float(v.digitalValue)) for v in cd.writeIORequest),
    )


def encode_command(cmd: Command, framing: Framing) -> bytes:
    """One datagram carrying ``cmd``; ``commandData`` only if it has content or is asked for.

    :func:`hg_iiwa.wire.write_command` writes the usual commands, the generated classes the rest
    (the same bytes, or the same error).
    """
    payload = write_command(cmd)
    if payload is None:
        return encode_command_pb(cmd, framing)
    return payload if framing is _RAW else frame(payload, framing)


def encode_command_pb(cmd: Command, framing: Framing) -> bytes:
    """:func:`encode_command` through the generated classes only: the reference."""
    m = pb.FRICommandMessage()
    m.header.messageIdentifier = cmd.message_identifier
    m.header.sequenceCounter = cmd.sequence
    m.header.reflectedSequenceCounter = cmd.reflected_sequence
    if (cmd.has_command_data or cmd.q is not None or cmd.tau is not None
            or cmd.wrench is not None or cmd.io):
        cd = m.commandData
        cd.SetInParent()
        if cmd.q is not None:
            _put_joints(cd.jointPosition, cmd.q, "commandData.jointPosition")
        if cmd.tau is not None:
            _put_joints(cd.jointTorque, cmd.tau, "commandData.jointTorque")
        if cmd.wrench is not None:
            cd.cartesianWrenchFeedForward.element.extend(
                np.asarray(cmd.wrench, dtype=float).tolist())
        for name, value in cmd.io:
            io = cd.writeIORequest.add()
            io.name = name
            io.type = pb.BOOLEAN
            io.direction = pb.OUTPUT
            io.digitalValue = int(value != 0.0)
    return _serialize(m, framing)
