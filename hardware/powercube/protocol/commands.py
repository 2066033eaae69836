"""Command bytes and motion ids of the PowerCube protocol (ref §2.1, §4.1): byte 0 of a
host → module frame, and byte 1 of a SET MOTION frame."""

from __future__ import annotations

from enum import IntEnum
from typing import Final


class Cmd(IntEnum):
    """Byte 0 of a host → module frame (ref §2.1)."""

    RESET = 0x00
    HOME = 0x01
    HALT = 0x02
    TOGGLEHOME = 0x03  # U: listed only, never used
    INTERNAL = 0x04  # vendor-internal: never sent
    WATCHDOG = 0x07
    SET_PARAM = 0x08
    RECALC_PID = 0x09  # unicast; the same byte is BAUDRATE on the broadcast id
    GET_PARAM = 0x0A
    SET_MOVE = 0x0B
    SET_ISTEP = 0x0D  # U: named only
    SAVE_POS = 0x0E
    START_MOVE = 0x0F
    SAVE_PARAMS = 0x10  # persists parameters: never sent by this driver (ref §9.6)


#: Byte 0 of the broadcast baud-rate command (same value as RECALC_PID, ref §2.1).
CMD_BAUDRATE_ALL: Final = 0x09
#: Byte 2 of a successful SET/simple-motion acknowledgement ``08 pp 64`` (ref §6.2, C*).
ACK_OK: Final = 0x64

#: Bare unicast commands: DLC 1, reply echoes byte 0 (ref §2.1).
BARE_COMMANDS: Final = frozenset({Cmd.RESET, Cmd.HOME, Cmd.HALT, Cmd.RECALC_PID})
#: Broadcast commands the driver may send (ref §4.2). Baud change and save-position are
#: deliberately absent (ref §9.6).
BROADCAST_COMMANDS: Final = frozenset(
    {Cmd.RESET, Cmd.HOME, Cmd.HALT, Cmd.WATCHDOG, Cmd.START_MOVE}
)


class Motion(IntEnum):
    """Byte 1 of a ``0x0B`` SET MOTION frame (ref §4.1). Extended = simple + 10."""

    FRAMP = 0x04
    FSTEP = 0x06
    FVEL = 0x07
    FCUR = 0x08
    IRAMP = 0x09
    ISTEP = 0x0B
    IVEL = 0x0C
    ICUR = 0x0D  # D: int32 (libm5api) vs int16 (RobWork/KTH); not used by the driver
    FRAMP_EXT = 0x0E
    FSTEP_EXT = 0x10
    FVEL_EXT = 0x11
    FCUR_EXT = 0x12
    IRAMP_EXT = 0x13
    ISTEP_EXT = 0x15
    IVEL_EXT = 0x16
    ICUR_EXT = 0x17


EXTENDED_OFFSET: Final = 10
#: Motion ids whose ACK is the extended ``0B mm <pos f32> <short state> <dio>`` (ref §6.2).
EXTENDED_MOTIONS: Final = frozenset(m for m in Motion if m >= Motion.FRAMP_EXT)


def is_extended(motion: int) -> bool:
    """True for the extended motion ids 0x0E…0x17 (ref §4.1)."""
    return 0x0E <= motion <= 0x17
