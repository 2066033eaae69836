"""Decoders of module → host replies (ref §6): matching a reply to its request by the
echoed bytes, checking and unpacking its content, naming a request for messages."""

from __future__ import annotations

import struct
from dataclasses import dataclass

from .commands import ACK_OK, Cmd, Motion, is_extended
from .params import PARAM_TYPES, Param
from .state import ShortState


class ReplyFormatError(ValueError):
    """A reply matched its request's id and echo bytes but its content is wrong."""


@dataclass(frozen=True, slots=True)
class MotionAck:
    """Content of an extended motion ACK ``0B mm <pos> <short> <dio>`` (ref §6.2): the
    position when the module processed the command (before the new motion)."""

    position: float
    short_state: ShortState
    dio: int


def expected_echo(request: bytes) -> bytes:
    """The bytes a reply must start with (ref §6.1): byte 0 for bare commands, bytes 0–1
    for GET, SET and SET MOTION."""
    if not request:
        raise ValueError("empty request")
    return request[:1] if len(request) == 1 else request[:2]


def matches(request: bytes, reply: bytes | bytearray) -> bool:
    """True when ``reply`` echoes ``request`` as libm5api requires (ref §6.1)."""
    echo = expected_echo(request)
    return bytes(reply[: len(echo)]) == echo


def decode_get_reply(param: int, reply: bytes | bytearray) -> float | int | tuple:
    """Value of a GET reply ``0A pp <value>`` (ref §6.2). 0x62 gives (pos, short, dio)."""
    fmt = PARAM_TYPES[param]
    size = struct.calcsize("<" + fmt)
    if len(reply) < 2 + size or reply[0] != Cmd.GET_PARAM or reply[1] != param:
        raise ReplyFormatError(
            f"GET 0x{param:02X} reply {bytes(reply).hex(' ')} is not 0A {param:02X} + {size} bytes"
        )
    values = struct.unpack_from("<" + fmt, reply, 2)
    if param == Param.ACT_FPOSSTATEDIO:
        return (values[0], ShortState(values[1]), values[2])
    return values[0]


def decode_set_ack(param: int, reply: bytes | bytearray, strict: bool = True) -> None:
    """Check a SET acknowledgement ``08 pp 64`` (ref §6.2). ``strict`` also requires byte 2
    = 0x64 as KTH does (C*); libm5api checks bytes 0–1 only."""
    if len(reply) < 2 or reply[0] != Cmd.SET_PARAM or reply[1] != param:
        raise ReplyFormatError(
            f"SET 0x{param:02X} ack {bytes(reply).hex(' ')} does not echo 08 {param:02X}")
    if strict and (len(reply) < 3 or reply[2] != ACK_OK):
        raise ReplyFormatError(
            f"SET 0x{param:02X} ack {bytes(reply).hex(' ')} lacks the 0x64 success byte: "
            "write failed")


def decode_motion_ack(
    motion: int, reply: bytes | bytearray, strict: bool = True
) -> MotionAck | None:
    """Decode a motion ACK (ref §6.2): extended → :class:`MotionAck`; simple → None after
    checking ``0B mm`` (and byte 2 = 0x64 when ``strict`` and present)."""
    if len(reply) < 2 or reply[0] != Cmd.SET_MOVE or reply[1] != motion:
        raise ReplyFormatError(
            f"motion 0x{motion:02X} ack {bytes(reply).hex(' ')} does not echo 0B {motion:02X}"
        )
    if is_extended(motion):
        if len(reply) < 8:
            raise ReplyFormatError(
                f"extended motion ack {bytes(reply).hex(' ')} has {len(reply)} bytes, not 8"
            )
        pos, short, dio = struct.unpack_from("<fBB", reply, 2)
        return MotionAck(pos, ShortState(short), dio)
    if strict and len(reply) >= 3 and reply[2] != ACK_OK:
        raise ReplyFormatError(f"motion ack {bytes(reply).hex(' ')} lacks the 0x64 success byte")
    return None


def decode_command_ack(cmd: int, reply: bytes | bytearray) -> None:
    """Check a bare-command reply: byte 0 echoes the command (ref §6.2)."""
    if len(reply) < 1 or reply[0] != cmd:
        raise ReplyFormatError(
            f"command 0x{cmd:02X} reply {bytes(reply).hex(' ')} does not echo it")


def describe_request(request: bytes) -> str:
    """A short human name for a request, for error messages: ``"GET ACT_STATE (0x27)"``."""
    cmd = request[0]
    if cmd == Cmd.GET_PARAM and len(request) > 1:
        return f"GET {_param_name(request[1])} (0x{request[1]:02X})"
    if cmd == Cmd.SET_PARAM and len(request) > 1:
        return f"SET {_param_name(request[1])} (0x{request[1]:02X})"
    if cmd == Cmd.SET_MOVE and len(request) > 1:
        try:
            name = Motion(request[1]).name
        except ValueError:
            name = "MOTION"
        return f"MOVE {name} (0x{request[1]:02X})"
    try:
        return Cmd(cmd).name
    except ValueError:
        return f"command 0x{cmd:02X}"


def _param_name(param: int) -> str:
    try:
        return Param(param).name
    except ValueError:
        return "PARAM"
