"""One CAN frame as one packet on a loopcan socket (fixed 24 bytes, little endian).

``timestamp`` (float64, python-can's clock: seconds since the epoch, set by the wire when
the frame's transmission ends), ``arbitration_id`` (uint32), flags (uint8: 1 extended id,
2 remote frame, 4 error frame), ``dlc`` (uint8), 8 data bytes (zero padded), 2 bytes
reserved. A client sends the same layout (its timestamp is ignored).
"""

from __future__ import annotations

import struct

import can

PACKET = struct.Struct("<dIBB8s2x")
SIZE = PACKET.size

EXTENDED = 1
REMOTE = 2
ERROR = 4

_new_message = object.__new__


def flags_of(msg: can.Message) -> int:
    return ((EXTENDED if msg.is_extended_id else 0) | (REMOTE if msg.is_remote_frame else 0)
            | (ERROR if msg.is_error_frame else 0))


def encode(msg: can.Message, timestamp: float = 0.0) -> bytes:
    """``msg`` as a packet (classic CAN: at most 8 data bytes)."""
    data = bytes(msg.data)
    if len(data) > 8 or msg.is_fd:
        raise can.CanOperationError("loopcan carries classic CAN frames (at most 8 data bytes)")
    return PACKET.pack(timestamp, msg.arbitration_id, flags_of(msg), len(data), data)


def encode_parts(timestamp: float, arbitration_id: int, flags: int, data: bytes) -> bytes:
    return PACKET.pack(timestamp, arbitration_id, flags, len(data), data)


def received(timestamp: float, arbitration_id: int, data: bytes | bytearray, flags: int = 0,
             channel: str | None = None) -> can.Message:
    """A received classic-CAN :class:`can.Message`, built without python-can's argument
    checks (the bytes come from a frame that was valid when it was sent): a simulated bus
    builds several per control cycle."""
    m: can.Message = _new_message(can.Message)
    m.timestamp = timestamp
    m.arbitration_id = arbitration_id
    m.is_extended_id = bool(flags & EXTENDED)
    m.is_remote_frame = bool(flags & REMOTE)
    m.is_error_frame = bool(flags & ERROR)
    m.channel = channel
    m.data = bytearray(data)
    m.dlc = len(m.data)
    m.is_fd = False
    m.is_rx = True
    m.bitrate_switch = False
    m.error_state_indicator = False
    return m


def decode(packet: bytes, channel: str | None = None) -> can.Message:
    """A received :class:`can.Message` from a packet (raises ``CanOperationError`` on a
    packet of the wrong size)."""
    if len(packet) != SIZE:
        raise can.CanOperationError(f"loopcan: a packet of {len(packet)} bytes, not {SIZE}")
    timestamp, arb, flags, dlc, data = PACKET.unpack(packet)
    return received(timestamp, arb, data[: min(dlc, 8)], flags, channel)
