"""The config word ``DEF_CONFIG``/``ACT_CONFIG`` (ref §5.3) and the setup word
``DEF_SETUP`` (ref §5.4)."""

from __future__ import annotations

from enum import IntFlag
from typing import Final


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
