"""The module state word ``ACT_STATE`` (ref §5.1) and the short state byte of extended
ACKs (ref §5.2): bits, fault classes, hints and the predicates of the proven drivers."""

from __future__ import annotations

from enum import IntFlag
from typing import Final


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


#: the same map as plain ints, NOT_OK left out (the simulated modules compress a state
#: word for every acknowledgement; IntFlag arithmetic costs microseconds per operation)
_SHORT_BITS: Final[tuple[tuple[int, int], ...]] = tuple(
    (int(s), int(w)) for s, w in SHORT_TO_STATE.items() if s is not ShortState.NOT_OK)
_NOT_OK: Final[int] = int(ShortState.NOT_OK)


def state_to_short(word: int, not_ok_mask: int = State.ERROR) -> int:
    """Compress a state word to the short byte; ``not_ok_mask`` chooses which bits set
    NOT_OK (ref §5.2, D). The inverse of :func:`short_to_state` on the mapped bits."""
    word = int(word)
    short = _NOT_OK if word & int(not_ok_mask) else 0
    for s_bit, w_bit in _SHORT_BITS:
        if word & w_bit:
            short |= s_bit
    return short
