"""Encoders of every host → module frame (ref §2, §3, §4).

A frame is an ``(arbitration_id, data)`` pair, ``data`` a ``bytes`` object whose length is
the DLC (ref §1: no padding). Nothing non-finite or out of range is encoded, and frames
this driver must never send (save to flash, DEF_* writes, the baud broadcast) cannot be
encoded at all (ref §9.5, §9.6).
"""

from __future__ import annotations

import math
import struct

from .commands import BARE_COMMANDS, BROADCAST_COMMANDS, EXTENDED_OFFSET, Cmd, Motion, is_extended
from .ids import ID_ALL, ID_GET, ID_PUT, check_module_id
from .params import LIMIT_PARAMS, PARAM_TYPES, WRITABLE_PARAMS

#: A CAN frame: ``(arbitration_id, data)``, ``len(data)`` the DLC.
Frame = tuple[int, bytes]


def _finite(value: float, what: str) -> float:
    v = float(value)
    if not math.isfinite(v):
        raise ValueError(f"{what} is {value!r}; only finite numbers are sent")
    if abs(v) > 3.4e38:
        raise ValueError(f"{what} = {value!r} does not fit a float32")
    return v


def encode_command(module: int, cmd: int) -> Frame:
    """A bare unicast command (RESET/HOME/HALT/RECALC_PID), DLC 1, to ``0x0E0 + id``
    (ref §2.1). SAVE_PARAMS is refused (ref §9.6)."""
    if cmd not in BARE_COMMANDS:
        raise ValueError(f"0x{cmd:02X} is not a bare command this driver sends")
    return ID_PUT + check_module_id(module), bytes((cmd,))


def encode_reset(module: int) -> Frame:
    """``PCube_resetModule``: ``00`` (ref §4.2)."""
    return encode_command(module, Cmd.RESET)


def encode_home(module: int) -> Frame:
    """``PCube_homeModule``: ``01`` (ref §4.2)."""
    return encode_command(module, Cmd.HOME)


def encode_halt(module: int) -> Frame:
    """``PCube_haltModule``: ``02`` (ref §4.2)."""
    return encode_command(module, Cmd.HALT)


def encode_broadcast(cmd: int, dlc: int = 2) -> Frame:
    """A broadcast on 0x100: ``[cmd, 0x00]`` (libm5api, ``dlc=2``) or ``[cmd]`` (KTH and
    RobWork, ``dlc=1``); both work on hardware (ref §2.1, D). Baud change and save-position
    are refused (ref §9.6)."""
    if cmd not in BROADCAST_COMMANDS:
        raise ValueError(f"0x{cmd:02X} is not a broadcast this driver sends")
    if dlc not in (1, 2):
        raise ValueError(f"broadcast DLC must be 1 or 2, not {dlc}")
    return ID_ALL, bytes((cmd, 0x00))[:dlc]


def encode_start_motion_all(dlc: int = 2) -> Frame:
    """``PCube_startMotionAll``: ``0F 00`` on 0x100 (ref §4.2, §4.3)."""
    return encode_broadcast(Cmd.START_MOVE, dlc)


def encode_watchdog_all(dlc: int = 2) -> Frame:
    """``PCube_serveWatchdogAll``: ``07 00`` on 0x100 (ref §6.4)."""
    return encode_broadcast(Cmd.WATCHDOG, dlc)


def encode_get_param(module: int, param: int) -> Frame:
    """GET ``0A pp`` to ``0x0C0 + id``, DLC 2 (ref §2.1, §3)."""
    if param not in PARAM_TYPES:
        raise ValueError(f"parameter 0x{param:02X} is not in the parameter table (ref §3.2)")
    return ID_GET + check_module_id(module), bytes((Cmd.GET_PARAM, param))


def encode_set_param(
    module: int, param: int, value: float | int, *, allow_limits: bool = False
) -> Frame:
    """SET ``08 pp <value LE>`` to ``0x0E0 + id``, DLC 2 + size (ref §3.1).

    Only :data:`WRITABLE_PARAMS` (and, with ``allow_limits``, :data:`LIMIT_PARAMS`) are
    encodable; DEF_* and flash/baud parameters never are (ref §9.5, §9.6).
    """
    if param not in WRITABLE_PARAMS and not (allow_limits and param in LIMIT_PARAMS):
        raise ValueError(f"parameter 0x{param:02X} is not written by this driver (ref §9.5-6)")
    fmt = PARAM_TYPES[param]
    if fmt == "f":
        payload = struct.pack("<f", _finite(value, f"parameter 0x{param:02X}"))
    else:
        try:
            payload = struct.pack("<" + fmt, int(value))
        except struct.error as exc:
            raise ValueError(f"parameter 0x{param:02X} value {value!r}: {exc}") from None
    return ID_PUT + check_module_id(module), bytes((Cmd.SET_PARAM, param)) + payload


def step_time_ms(t: float) -> int:
    """Seconds → the uint16 millisecond step time on the wire (ref §4.1), rounded; 1…65535."""
    seconds = _finite(t, "step time")
    ms = round(seconds * 1000.0)
    if not 1 <= ms <= 0xFFFF:
        raise ValueError(f"step time {t!r} s is outside 1 ms … 65.535 s (uint16 ms, ref §4.1)")
    return ms


def encode_move(module: int, motion: int, value: float, t: float | None = None) -> Frame:
    """SET MOTION ``0B mm <f32>`` (ramp/vel/cur, DLC 6) or ``0B mm <f32> <u16 ms>`` (step,
    DLC 8), ref §4.1. ``t`` is in seconds, converted to ms here (the wire edge)."""
    base = motion - EXTENDED_OFFSET if is_extended(motion) else motion
    if base not in (Motion.FRAMP, Motion.FSTEP, Motion.FVEL, Motion.FCUR):
        raise ValueError(f"motion 0x{motion:02X} is not a float motion this driver sends")
    payload = struct.pack("<f", _finite(value, f"motion 0x{motion:02X} value"))
    if base == Motion.FSTEP:
        if t is None:
            raise ValueError("a step move needs its time")
        payload += struct.pack("<H", step_time_ms(t))
    elif t is not None:
        raise ValueError(f"motion 0x{motion:02X} takes no time argument")
    return ID_PUT + check_module_id(module), bytes((Cmd.SET_MOVE, motion)) + payload


def encode_move_ramp(module: int, pos: float, extended: bool = False) -> Frame:
    """FRAMP ``0B 04 <pos>`` / extended ``0B 0E <pos>`` (``PCube_movePos``, ref §4.2)."""
    return encode_move(module, Motion.FRAMP_EXT if extended else Motion.FRAMP, pos)


def encode_move_step(module: int, pos: float, t: float, extended: bool = False) -> Frame:
    """FSTEP ``0B 06 <pos> <ms>`` / extended ``0B 10 …`` (``PCube_moveStep``, ref §4.2)."""
    return encode_move(module, Motion.FSTEP_EXT if extended else Motion.FSTEP, pos, t)


def encode_move_vel(module: int, vel: float, extended: bool = False) -> Frame:
    """FVEL ``0B 07 <v>`` / extended ``0B 11 <v>`` (``PCube_moveVel``, ref §4.2)."""
    return encode_move(module, Motion.FVEL_EXT if extended else Motion.FVEL, vel)


def pack_step_into(buf: bytearray, pos: float, t_ms: int) -> None:
    """Write position and ms into an 8-byte step frame buffer in place (bytes 2…7), for the
    control loop's pre-built frames. The caller has validated ``pos`` and ``t_ms``."""
    struct.pack_into("<fH", buf, 2, pos, t_ms)
