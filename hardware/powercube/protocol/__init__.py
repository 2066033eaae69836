"""PowerCube (amtec "M5 API") CAN wire protocol: pure encode/decode functions on bytes.

Every number here comes from the project's PowerCube protocol reference
(``powercube-protocol.md``, cited as "ref §n"); facts the reference marks uncertain (D/U) are
named as such next to the constant and are configurable in the driver, never assumed
silently. Nothing in this package touches a bus: a frame is an ``(arbitration_id, data)``
pair, ``data`` a ``bytes`` object whose length is the DLC (ref §1: no padding). Byte order
is little-endian, floats IEEE-754 single (ref §3.1).

One module per part of the reference; this facade re-exports them all, so users write
``from hardware.powercube import protocol as p`` and ``p.Cmd``, ``p.encode_get_param``:

``ids`` (CAN ids, module ids, §1) · ``commands`` (command bytes, motion ids, §2.1, §4.1) ·
``params`` (the typed parameter table, writable parameters, firmware gates, §3) · ``state``
(state word and short state, §5.1-5.2) · ``config`` (config and setup words, §5.3-5.4) ·
``api_errors`` (the C library's error codes, §5.6) · ``frames`` (encoders, §2-4) ·
``replies`` (matching and decoding replies, §6).
"""

from __future__ import annotations

from .api_errors import API_ERRORS, api_error_name
from .commands import (
    ACK_OK,
    BARE_COMMANDS,
    BROADCAST_COMMANDS,
    CMD_BAUDRATE_ALL,
    EXTENDED_MOTIONS,
    EXTENDED_OFFSET,
    Cmd,
    Motion,
    is_extended,
)
from .config import UNKNOWN_CONFIG_BITS, Config, Setup
from .frames import (
    Frame,
    encode_broadcast,
    encode_command,
    encode_get_param,
    encode_halt,
    encode_home,
    encode_move,
    encode_move_ramp,
    encode_move_step,
    encode_move_vel,
    encode_reset,
    encode_set_param,
    encode_start_motion_all,
    encode_watchdog_all,
    pack_step_into,
    step_time_ms,
)
from .ids import (
    ID_ACK,
    ID_ALL,
    ID_BASE_MASK,
    ID_GET,
    ID_PUT,
    ID_STATE,
    MAX_MODULE_ID,
    MIN_MODULE_ID,
    check_module_id,
    module_of_reply,
    reply_id,
)
from .params import (
    LIMIT_PARAMS,
    PARAM_TYPES,
    VERSION_SETUP_MIN,
    WRITABLE_PARAMS,
    Param,
    param_size,
    supports_pos_state_dio,
    supports_setup_word,
)
from .replies import (
    MotionAck,
    ReplyFormatError,
    decode_command_ack,
    decode_get_reply,
    decode_motion_ack,
    decode_set_ack,
    describe_request,
    expected_echo,
    matches,
)
from .state import (
    FAULT_BITS,
    POWER_CYCLE_BITS,
    SHORT_TO_STATE,
    ShortState,
    State,
    fault_hint,
    homing_finished,
    is_fault,
    motion_finished,
    needs_power_cycle,
    short_to_state,
    state_names,
    state_to_short,
)

__all__ = [
    "ACK_OK",
    "API_ERRORS",
    "BARE_COMMANDS",
    "BROADCAST_COMMANDS",
    "CMD_BAUDRATE_ALL",
    "EXTENDED_MOTIONS",
    "EXTENDED_OFFSET",
    "FAULT_BITS",
    "ID_ACK",
    "ID_ALL",
    "ID_BASE_MASK",
    "ID_GET",
    "ID_PUT",
    "ID_STATE",
    "LIMIT_PARAMS",
    "MAX_MODULE_ID",
    "MIN_MODULE_ID",
    "PARAM_TYPES",
    "POWER_CYCLE_BITS",
    "SHORT_TO_STATE",
    "UNKNOWN_CONFIG_BITS",
    "VERSION_SETUP_MIN",
    "WRITABLE_PARAMS",
    "Cmd",
    "Config",
    "Frame",
    "Motion",
    "MotionAck",
    "Param",
    "ReplyFormatError",
    "Setup",
    "ShortState",
    "State",
    "api_error_name",
    "check_module_id",
    "decode_command_ack",
    "decode_get_reply",
    "decode_motion_ack",
    "decode_set_ack",
    "describe_request",
    "encode_broadcast",
    "encode_command",
    "encode_get_param",
    "encode_halt",
    "encode_home",
    "encode_move",
    "encode_move_ramp",
    "encode_move_step",
    "encode_move_vel",
    "encode_reset",
    "encode_set_param",
    "encode_start_motion_all",
    "encode_watchdog_all",
    "expected_echo",
    "fault_hint",
    "homing_finished",
    "is_extended",
    "is_fault",
    "matches",
    "module_of_reply",
    "motion_finished",
    "needs_power_cycle",
    "pack_step_into",
    "param_size",
    "reply_id",
    "short_to_state",
    "state_names",
    "state_to_short",
    "step_time_ms",
    "supports_pos_state_dio",
    "supports_setup_word",
]
