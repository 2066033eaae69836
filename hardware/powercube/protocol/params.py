"""The PowerCube parameter table (ref §3.2): ids, wire types, which the driver may write,
and the firmware gates of the parameters that not every firmware has."""

from __future__ import annotations

import struct
from enum import IntEnum
from typing import Final


class Param(IntEnum):
    """Parameter ids (ref §3.2). Only those the driver or the simulator use are named;
    :data:`PARAM_TYPES` has the full typed table."""

    DEF_HOMEOFFSET = 0x00
    DEF_GEARRATIO = 0x01
    DEF_LINEARRATIO = 0x02
    DEF_MINPOS = 0x03
    DEF_MAXPOS = 0x04
    DEF_MAXDELTAPOS = 0x05
    DEF_MAXVEL = 0x0A
    DEF_MAXACC = 0x0C
    DEF_MAXCUR = 0x0E
    DEF_HOMEVEL = 0x0F
    DEF_HOMEACC = 0x10
    DEF_SERIALNO = 0x1A
    DEF_CONFIG = 0x1B
    DEF_INCPERTURN = 0x1C
    DEF_VERSION = 0x1D
    DEF_ADDRESS = 0x20
    DEF_CANBAUDRATE = 0x22
    ACT_DIODATA = 0x26
    ACT_STATE = 0x27
    ACT_CONFIG = 0x39
    ACT_FPOS = 0x3C
    ACT_FDELTAPOS = 0x3F
    ACT_FMAXDELTAPOS = 0x40
    ACT_FVEL = 0x41
    ACT_FIPOLVEL = 0x42
    ACT_FMINPOS = 0x45
    ACT_FMAXPOS = 0x46
    ACT_FMAXVEL = 0x48
    ACT_FMAXACC = 0x4A
    ACT_FMAXCUR = 0x4C
    ACT_FCUR = 0x4D
    TARGET_POS = 0x4E
    ACT_FRAMPVEL = 0x4F
    ACT_FRAMPACC = 0x50
    DEF_BURNCOUNT = 0x57
    DEF_SETUP = 0x58
    ACT_FPOSSTATEDIO = 0x62
    ACT_FSAVEPOS = 0x63


#: struct format (without byte-order prefix) of each parameter value on the wire (ref §3.2).
#: ``"fBB"`` is the 6-byte position + short state + DIO of 0x62.
PARAM_TYPES: Final[dict[int, str]] = {
    **{p: "f" for p in (0x00, 0x01, 0x02, 0x03, 0x04, 0x05, 0x06, 0x07, 0x08, 0x09, 0x0A,
                        0x0B, 0x0C, 0x0D, 0x0E, 0x0F, 0x10)},
    0x19: "I", 0x1A: "I", 0x1B: "I", 0x1C: "I",
    0x1D: "H", 0x1E: "H", 0x1F: "H",
    0x20: "B", 0x22: "B", 0x23: "B",
    0x24: "i", 0x25: "i", 0x26: "I", 0x27: "I", 0x28: "i", 0x29: "i", 0x2A: "i", 0x2B: "i",
    0x2C: "i", 0x35: "h", 0x36: "i", 0x39: "I", 0x3A: "B",
    **{p: "f" for p in (0x3B, 0x3C, 0x3D, 0x3E, 0x3F, 0x40, 0x41, 0x42, 0x45, 0x46, 0x48,
                        0x4A, 0x4C, 0x4D, 0x4E, 0x4F, 0x50, 0x59)},
    0x51: "h", 0x52: "h", 0x53: "h", 0x54: "h", 0x55: "h", 0x56: "h",
    0x57: "B", 0x58: "I", 0x5A: "i",
    **{p: "i" for p in range(0x5B, 0x62)},
    0x62: "fBB", 0x63: "f", 0x64: "f", 0x65: "i", 0x66: "h",
    0x67: "i", 0x68: "i", 0x69: "H",
    **{p: "h" for p in range(0x6C, 0x70)},
    **{p: "f" for p in range(0x70, 0x7A)},
    **{p: "i" for p in range(0x7A, 0x80)},
    0x80: "i", 0x81: "f", 0x82: "i",
}

#: Parameters the driver may write in normal operation: config word, ramp velocity and
#: acceleration. Active limits (0x40/0x45/0x46/0x48/0x4A/0x4C) are writable by the modules
#: but writing them to PRL modules caused errors (ref §9.5), so the driver keeps its limits
#: on the host; they are encodable only with ``allow_limits=True`` (used by the simulator's
#: tests). DEF_* parameters (identity, baud, flash) are never encodable (ref §9.6).
WRITABLE_PARAMS: Final = frozenset({Param.ACT_CONFIG, Param.ACT_FRAMPVEL, Param.ACT_FRAMPACC})
LIMIT_PARAMS: Final = frozenset(
    {Param.ACT_FMAXDELTAPOS, Param.ACT_FMINPOS, Param.ACT_FMAXPOS, Param.ACT_FMAXVEL,
     Param.ACT_FMAXACC, Param.ACT_FMAXCUR}
)


def param_size(param: int) -> int:
    """Bytes the value of ``param`` occupies on the wire (ref §3.1)."""
    return struct.calcsize("<" + PARAM_TYPES[param])


#: Firmware gates of libm5api (ref §3.2): 0x58 needs ≥ 0x3500; 0x62/0x63 need ≥ 0x2518 and
#: not 0x3500…0x3517.
VERSION_SETUP_MIN: Final = 0x3500


def supports_setup_word(version: int) -> bool:
    """``DEF_SETUP`` (0x58) is readable from firmware 0x3500 (ref §3.2)."""
    return version >= VERSION_SETUP_MIN


def supports_pos_state_dio(version: int) -> bool:
    """``ACT_FPOSSTATEDIO`` (0x62) gate of the IPA driver, which ran on real PRL arms:
    version > 0x3518, or 0x2518 < version < 0x3000 (ref §3.2, PowerCubeCtrl.h
    ``VERSION_ELECTR*``). It is stricter than libm5api's (≥ 0x2518 and not
    0x3500…0x3517): where the two differ the driver reads 0x3C and 0x27 instead, which costs
    one more request but cannot ask a firmware for a read it lacks."""
    return version > 0x3518 or 0x2518 < version < 0x3000
