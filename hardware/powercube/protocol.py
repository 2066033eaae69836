"""PowerCube (amtec "M5 API") CAN wire protocol: pure encode/decode functions on bytes.

Every number here comes from the project's PowerCube protocol reference
(``powercube-protocol.md``, cited as "ref §n"); facts the reference marks uncertain (D/U) are
named as such next to the constant and are configurable in the driver, never assumed
silently. Nothing in this module touches a bus: a frame is an ``(arbitration_id, data)``
pair, ``data`` a ``bytes`` object whose length is the DLC (ref §1: no padding).

Byte order is little-endian, floats IEEE-754 single (ref §3.1).
"""

from __future__ import annotations

import math
import struct
from dataclasses import dataclass
from enum import IntEnum, IntFlag
from typing import Final

# ---------------------------------------------------------------------------------------
# Identifiers (ref §1)
# ---------------------------------------------------------------------------------------

#: Host → module commands, parameter writes and motion commands: ``0x0E0 + id``.
ID_PUT: Final = 0x0E0
#: Host → module parameter reads: ``0x0C0 + id``.
ID_GET: Final = 0x0C0
#: Module → host replies: ``0x0A0 + id``.
ID_ACK: Final = 0x0A0
#: Host → all modules broadcast, never answered.
ID_ALL: Final = 0x100
#: Module → host "MSGID_STATE" frames, ``0x060 + id``: when a module sends them is unknown
#: (ref §1, U). The driver logs them and never relies on them.
ID_STATE: Final = 0x060
#: Module ids are 1…31 (ref §1).
MIN_MODULE_ID: Final = 1
MAX_MODULE_ID: Final = 31
#: Mask that, with :data:`ID_ACK`, passes exactly 0x0A0…0x0BF (ref §1).
ID_BASE_MASK: Final = 0x7E0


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


# ---------------------------------------------------------------------------------------
# State word (ref §5.1), short state (§5.2), config (§5.3), setup (§5.4)
# ---------------------------------------------------------------------------------------


class State(IntFlag):
    """The 32-bit module state word ``ACT_STATE`` (0x27), ref §5.1."""

    ERROR = 0x00000001
    HOME = 0x00000002
    HALT = 0x00000004
    POWERFAULT = 0x00000008
    TOW_ERROR = 0x00000010
    COMM_ERROR = 0x00000020
    SWR = 0x00000040
    SW1 = 0x00000080
    SW2 = 0x00000100
    BRAKEACTIVE = 0x00000200
    CURLIMIT = 0x00000400
    MOTION = 0x00000800
    RAMP_ACC = 0x00001000
    RAMP_STEADY = 0x00002000
    RAMP_DEC = 0x00004000
    RAMP_END = 0x00008000
    INPROGRESS = 0x00010000
    FULLBUFFER = 0x00020000
    POW_VOLT_ERR = 0x00040000
    POW_FET_TEMP = 0x00080000
    POW_WDG_TEMP = 0x00100000
    POW_SHORTCUR = 0x00200000
    POW_HALLERR = 0x00400000
    POW_INTEGRALERR = 0x00800000
    CPU_OVERLOAD = 0x01000000
    BEYOND_HARD = 0x02000000
    BEYOND_SOFT = 0x04000000
    #: D: LOGIC_VOLT (libm5api) vs POW_SETUP_ERR (RobWork/KTH); fatal either way (ref §5.1).
    LOGIC_VOLT_OR_SETUP_ERR = 0x08000000


#: Bits whose fault RESET cannot clear: power cycle (ref §5.1, §9.4). POW_VOLT_ERR is not
#: here: it clears with RESET once the motor voltage is back (emergency stop released).
POWER_CYCLE_BITS: Final = (
    State.POW_FET_TEMP | State.POW_WDG_TEMP | State.POW_SHORTCUR | State.POW_HALLERR
    | State.POW_INTEGRALERR | State.CPU_OVERLOAD | State.LOGIC_VOLT_OR_SETUP_ERR
)
#: Bits that mean the module refuses motion (ref §5.1, §9.3).
FAULT_BITS: Final = (
    State.ERROR | State.HALT | State.POWERFAULT | State.TOW_ERROR | State.COMM_ERROR
    | State.BEYOND_HARD | State.BEYOND_SOFT | State.POW_VOLT_ERR | POWER_CYCLE_BITS
)

_STATE_HINTS: Final[dict[State, str]] = {
    State.POW_VOLT_ERR: "motor voltage below minimum: check the emergency stop, then reset",
    State.POW_FET_TEMP: "power transistors overheated: power cycle",
    State.POW_WDG_TEMP: "motor winding overheated: power cycle",
    State.POW_SHORTCUR: "short circuit: power cycle",
    State.POW_HALLERR: "Hall sensor error: power cycle",
    State.POW_INTEGRALERR: "drive overloaded (I²t): power cycle",
    State.CPU_OVERLOAD: "CPU/current-controller link broke down: power cycle",
    State.LOGIC_VOLT_OR_SETUP_ERR: "logic voltage / current-controller setup error: power cycle",
    State.BEYOND_HARD: "hard limit reached: follow the manual's recovery procedure",
    State.BEYOND_SOFT: "soft limit reached (automatic emergency stop): reset",
    State.TOW_ERROR: "following error exceeded MaxDeltaPos (overload?): reset",
    State.COMM_ERROR: "data transmission error (cable, terminator, grounding): reset",
    State.HALT: "halted: reset",
}


def state_names(word: int) -> str:
    """The set bits of a state word by name, e.g. ``"HOME|RAMP_END"`` (ref §5.1)."""
    names = [s.name for s in State if word & s and s.name]
    return "|".join(names) if names else "0"


def needs_power_cycle(word: int) -> bool:
    """True when the state word holds a fault that RESET cannot clear (ref §5.1, §9.4)."""
    return bool(word & POWER_CYCLE_BITS)


def is_fault(word: int) -> bool:
    """True when the module refuses motion: ERROR, HALT or any fault bit (ref §5.1)."""
    return bool(word & FAULT_BITS)


def fault_hint(word: int) -> str:
    """One phrase per fault bit that says what it means and how to clear it (ref §5.1)."""
    hints = [h for bit, h in _STATE_HINTS.items() if word & bit]
    if not hints and word & State.ERROR:
        hints.append("error: reset")
    return "; ".join(hints)


def homing_finished(word: int) -> bool:
    """libm5api's homing-finished predicate: HOME and RAMP_END (ref §5.1)."""
    return bool(word & State.HOME) and bool(word & State.RAMP_END)


def motion_finished(word: int) -> bool:
    """libm5api's / thesis Appendix 1's motion-finished predicate: not MOTION (ref §5.1)."""
    return not word & State.MOTION


class ShortState(IntFlag):
    """Short state byte of extended ACKs and of the 0x62 reply (ref §5.2).

    D on bit 0: NOT_OK is ERROR only (libm5api, KTH) or "ERROR or not HOME or HALTED" (the
    manual text in RobWork); the driver reads the full word before concluding (ref §5.2).
    """

    NOT_OK = 0x01
    SWR = 0x02
    SW1 = 0x04
    SW2 = 0x08
    MOTION = 0x10
    RAMP_END = 0x20
    INPROGRESS = 0x40
    FULLBUFFER = 0x80


#: Short-state bit → state-word bit, libm5api's expansion (ref §5.2).
SHORT_TO_STATE: Final[dict[ShortState, State]] = {
    ShortState.NOT_OK: State.ERROR,
    ShortState.SWR: State.SWR,
    ShortState.SW1: State.SW1,
    ShortState.SW2: State.SW2,
    ShortState.MOTION: State.MOTION,
    ShortState.RAMP_END: State.RAMP_END,
    ShortState.INPROGRESS: State.INPROGRESS,
    ShortState.FULLBUFFER: State.FULLBUFFER,
}


def short_to_state(short: int) -> State:
    """Expand a short state byte to state-word bits as libm5api does (ref §5.2)."""
    word = 0
    for s_bit, w_bit in SHORT_TO_STATE.items():
        if short & s_bit:
            word |= w_bit
    return State(word)


def state_to_short(word: int, not_ok_mask: int = State.ERROR) -> int:
    """Compress a state word to the short byte; ``not_ok_mask`` chooses which bits set
    NOT_OK (ref §5.2, D). The inverse of :func:`short_to_state` on the mapped bits."""
    short = ShortState.NOT_OK if word & not_ok_mask else 0
    for s_bit, w_bit in SHORT_TO_STATE.items():
        if s_bit is not ShortState.NOT_OK and word & w_bit:
            short |= s_bit
    return int(short)


class Config(IntFlag):
    """Config word ``DEF_CONFIG`` (0x1B) / ``ACT_CONFIG`` (0x39), ref §5.3."""

    ENCODER = 0x00000001
    RESOLVER = 0x00000002
    ABSOLUTE_FEEDBACK = 0x00000004
    BRAKE_PRESENT = 0x00000008
    BRAKE_AT_POWERON = 0x00000010
    SWR_WITH_ENCODERZERO = 0x00000020
    SWR_AT_FALLING_EDGE = 0x00000040
    CHANGE_SWR_TO_LIMIT = 0x00000080
    SWR_ENABLED = 0x00000100
    SWR_LOW_ACTIVE = 0x00000200
    SWR_EQ_POSLIMIT = 0x00000400
    # libm5api m5apiw32.h and KTH powercube_defines.h agree on these (issue 14 point 6)
    SW1_ENABLED = 0x00000800
    SW1_LOW_ACTIVE = 0x00001000
    SW1_EQ_POSLIMIT = 0x00002000
    SW2_ENABLED = 0x00004000
    SW2_LOW_ACTIVE = 0x00008000
    SW2_EQ_POSLIMIT = 0x00010000
    LINEAR = 0x00020000
    OPENBRAKE_ON_SW2 = 0x00040000
    ALLOW_FULL_CUR = 0x00080000
    M3_COMPATIBLE = 0x00100000  # U: meaning unknown; the driver never changes it
    LINEAR_SCREW = 0x00200000
    DISABLE_ON_HALT = 0x00800000
    WATCHDOG_ENABLE = 0x01000000
    ZERO_MOVE_AFTER_HOK = 0x02000000
    DISABLE_ACK = 0x04000000  # I: the module stops sending ACKs; the driver refuses it
    SYNC_MOTION = 0x08000000
    SYNC_TRANSMIT = 0x10000000  # U
    CAN_RS232_COMM = 0x40000000
    PROFI_RS485_COMM = 0x80000000


#: Config bits of unknown meaning (ref §4.3, §5.3): changing them is refused by the driver.
UNKNOWN_CONFIG_BITS: Final = Config.M3_COMPATIBLE | Config.SYNC_TRANSMIT


class Setup(IntFlag):
    """Setup word ``DEF_SETUP`` (0x58, fw ≥ 0x3500), ref §5.4."""

    ENCODER = 0x1
    RESOLVER = 0x2
    ABSOLUTE_FEEDBACK = 0x4
    IO_4IN_4OUT = 0x8
    IO_3IN_ENC_IN = 0x10
    IO_3IN_ENC_OUT = 0x20
    RS232 = 0x40
    CAN = 0x200
    PROFIBUS = 0x400
    USE_M3ID = 0x800
    USE_M4ID = 0x1000
    USE_CANOPEN = 0x2000
    INVERT_MOTORDIR = 0x4000
    SW2_AS_ENABLE = 0x8000
    SW2_AS_BRAKE = 0x10000
    ERROR_TO_OUT0 = 0x20000
    IO_GRIPPER_CONTROL = 0x80000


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


#: Host-side API error codes of the C library, for reading old logs (ref §5.6).
API_ERRORS: Final[dict[int, str]] = {
    0: "OK",
    -201: "ERRID_DEV_FUNCTIONNOTAVAILABLE", -202: "ERRID_DEV_NOINITSTRING",
    -203: "ERRID_DEV_NODEVICENAME", -204: "ERRID_DEV_BADINITSTRING",
    -205: "ERRID_DEV_INITERROR", -206: "ERRID_DEV_NOTINITIALIZED",
    -207: "ERRID_DEV_WRITEERROR", -208: "ERRID_DEV_READERROR",
    -209: "ERRID_DEV_WRITETIMEOUT", -210: "ERRID_DEV_READTIMEOUT",
    -211: "ERRID_DEV_WRONGMESSAGEID", -212: "ERRID_DEV_WRONGCOMMANDID",
    -213: "ERRID_DEV_WRONGPARAMETERID", -214: "ERRID_DEV_EXITERROR",
    -215: "ERRID_DEV_NOMODULES", -216: "ERRID_DEV_WRONGDEVICEID",
    -217: "ERRID_DEV_NOLIBRARY", -218: "ERRID_DEV_ISINITIALIZED",
    -227: "ERRID_DEV_WRONGMODULEID", -228: "ERRID_DEV_MODULEERROR",
    -229: "ERRID_DEV_WAITTIMEOUT",
    -230: "ERRID_DEV_OPENINIFILE/CONNECTIONNOTINIT",  # D (ref §5.6)
    -231: "ERRID_DEV_PARSERERROR",
    1: "SocketCAN back-end read error/timeout (+1)",
}


def api_error_name(code: int) -> str:
    """Name of a C-API return code (ref §5.6); codes −219…−226 are EMS/MP55/FTC id errors."""
    if code in API_ERRORS:
        return API_ERRORS[code]
    if -226 <= code <= -219:
        return "ERRID_DEV_(EMS/MP55/SCHUNKFTC)_ID"
    if -310 <= code <= -300:
        return "ERRID_MOD"
    if -417 <= code <= -400:
        return "ERRID_IO"
    return f"unknown({code})"


# ---------------------------------------------------------------------------------------
# Frame encoding (ref §2, §3, §4)
# ---------------------------------------------------------------------------------------

Frame = tuple[int, bytes]


def check_module_id(module: int) -> int:
    """Return ``module`` if it is a valid id 1…31 (ref §1), else raise ValueError."""
    if not isinstance(module, int) or not MIN_MODULE_ID <= module <= MAX_MODULE_ID:
        raise ValueError(f"module id {module!r} is outside 1…31 (protocol reference §1)")
    return module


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


# ---------------------------------------------------------------------------------------
# Reply decoding (ref §6)
# ---------------------------------------------------------------------------------------


class ReplyFormatError(ValueError):
    """A reply matched its request's id and echo bytes but its content is wrong."""


@dataclass(frozen=True, slots=True)
class MotionAck:
    """Content of an extended motion ACK ``0B mm <pos> <short> <dio>`` (ref §6.2): the
    position when the module processed the command (before the new motion)."""

    position: float
    short_state: ShortState
    dio: int


def reply_id(module: int) -> int:
    """The CAN id a module answers on: ``0x0A0 + id`` (ref §1)."""
    return ID_ACK + check_module_id(module)


def module_of_reply(arbitration_id: int) -> int | None:
    """The module id of a reply frame id 0x0A1…0x0BF, or None (ref §1)."""
    if arbitration_id & ID_BASE_MASK == ID_ACK and arbitration_id != ID_ACK:
        return arbitration_id - ID_ACK
    return None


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
