"""Byte-level tests of every frame against the PowerCube protocol reference.

Expected bytes are literal (the reference's worked examples, §4.4) or computed here with
``struct`` independently of the code under test.
"""

from __future__ import annotations

import math
import struct

import pytest
from hypothesis import given
from hypothesis import strategies as st

from hardware.powercube import protocol as p

# -- worked examples, reference §4.4 (module id 3) -----------------------------------------


def test_worked_example_read_position() -> None:
    assert p.encode_get_param(3, p.Param.ACT_FPOS) == (0x0C3, bytes.fromhex("0A 3C"))
    reply = bytes.fromhex("0A 3C") + struct.pack("<f", 1.25)
    assert p.decode_get_reply(p.Param.ACT_FPOS, reply) == 1.25
    assert p.reply_id(3) == 0x0A3


def test_worked_example_read_state_word() -> None:
    assert p.encode_get_param(3, p.Param.ACT_STATE) == (0x0C3, bytes.fromhex("0A 27"))
    word = p.decode_get_reply(p.Param.ACT_STATE, bytes.fromhex("0A 27 02 80 00 00"))
    assert word == 0x8002
    assert p.State(word) == p.State.HOME | p.State.RAMP_END
    assert p.homing_finished(word)
    assert p.motion_finished(word)
    assert p.state_names(word) == "HOME|RAMP_END"


def test_worked_example_set_ramp_velocity() -> None:
    assert p.encode_set_param(3, p.Param.ACT_FRAMPVEL, 0.5) == (
        0x0E3, bytes.fromhex("08 4F 00 00 00 3F"))
    p.decode_set_ack(p.Param.ACT_FRAMPVEL, bytes.fromhex("08 4F 64"))


def test_worked_example_ramp_moves() -> None:
    assert p.encode_move_ramp(3, 1.0) == (0x0E3, bytes.fromhex("0B 04 00 00 80 3F"))
    assert p.encode_move_ramp(3, 1.0, extended=True) == (
        0x0E3, bytes.fromhex("0B 0E 00 00 80 3F"))
    ack = p.decode_motion_ack(
        0x0E, bytes.fromhex("0B 0E") + struct.pack("<f", 0.75) + bytes((0x30, 0x05)))
    assert ack == p.MotionAck(0.75, p.ShortState.MOTION | p.ShortState.RAMP_END, 5)


def test_worked_example_step() -> None:
    assert p.encode_move_step(3, 0.5, 0.050) == (
        0x0E3, bytes.fromhex("0B 06 00 00 00 3F 32 00"))


def test_worked_example_enable_sync_motion() -> None:
    assert p.encode_set_param(3, p.Param.ACT_CONFIG, 0 | p.Config.SYNC_MOTION) == (
        0x0E3, bytes.fromhex("08 39 00 00 00 08"))


def test_worked_example_bare_commands() -> None:
    assert p.encode_reset(3) == (0x0E3, b"\x00")
    assert p.encode_home(3) == (0x0E3, b"\x01")
    assert p.encode_halt(3) == (0x0E3, b"\x02")


def test_worked_example_start_all() -> None:
    assert p.encode_start_motion_all() == (0x100, bytes.fromhex("0F 00"))
    assert p.encode_start_motion_all(dlc=1) == (0x100, b"\x0f")


# -- every frame type ------------------------------------------------------------------------


@pytest.mark.parametrize("module", [1, 6, 31])
def test_ids(module: int) -> None:
    assert p.encode_get_param(module, 0x27)[0] == 0x0C0 + module
    assert p.encode_reset(module)[0] == 0x0E0 + module
    assert p.reply_id(module) == 0x0A0 + module
    assert p.module_of_reply(0x0A0 + module) == module


def test_module_of_reply_rejects_other_ids() -> None:
    for arb in (0x0A0, 0x0C1, 0x0E1, 0x100, 0x061, 0x0C0):
        assert p.module_of_reply(arb) is None


@pytest.mark.parametrize("bad", [0, 32, -1, 1.5])
def test_module_id_range(bad: object) -> None:
    with pytest.raises(ValueError, match="1…31"):
        p.encode_reset(bad)  # type: ignore[arg-type]


@pytest.mark.parametrize(
    ("param", "value", "payload"),
    [
        (p.Param.ACT_FRAMPVEL, 0.25, struct.pack("<f", 0.25)),
        (p.Param.ACT_FRAMPACC, 1.5, struct.pack("<f", 1.5)),
        (p.Param.ACT_CONFIG, 0x08100000, struct.pack("<I", 0x08100000)),
    ],
)
def test_set_param_frames(param: int, value: float, payload: bytes) -> None:
    arb, data = p.encode_set_param(2, param, value)
    assert arb == 0x0E2
    assert data == bytes((0x08, param)) + payload
    assert len(data) == 2 + len(payload)


def test_set_limit_params_only_when_allowed() -> None:
    with pytest.raises(ValueError, match="not written"):
        p.encode_set_param(2, p.Param.ACT_FMAXVEL, 1.0)
    assert p.encode_set_param(2, p.Param.ACT_FMAXVEL, 1.0, allow_limits=True)[1] == (
        bytes((0x08, 0x48)) + struct.pack("<f", 1.0))


@pytest.mark.parametrize("param", [0x01, 0x1A, 0x20, 0x22, 0x58, 0x27, 0x3C])
def test_persistent_and_read_only_params_refused(param: int) -> None:
    with pytest.raises(ValueError):
        p.encode_set_param(1, param, 1)


def test_flash_and_baud_never_encodable() -> None:
    with pytest.raises(ValueError):
        p.encode_command(1, p.Cmd.SAVE_PARAMS)
    with pytest.raises(ValueError):
        p.encode_broadcast(p.CMD_BAUDRATE_ALL)
    with pytest.raises(ValueError):
        p.encode_broadcast(p.Cmd.SAVE_POS)


@pytest.mark.parametrize(
    ("param", "fmt", "value"),
    [
        (0x1D, "<H", 0x4638),  # DEF_VERSION uint16
        (0x1A, "<I", 20278),  # DEF_SERIALNO uint32
        (0x20, "<B", 8),  # DEF_ADDRESS uint8
        (0x35, "<h", -321),  # ACT_ICUR int16
        (0x24, "<i", -123456),  # ACT_IPOSCOUNT int32
        (0x41, "<f", -0.125),  # ACT_FVEL float
    ],
)
def test_get_reply_types(param: int, fmt: str, value: float) -> None:
    assert p.encode_get_param(4, param) == (0x0C4, bytes((0x0A, param)))
    reply = bytes((0x0A, param)) + struct.pack(fmt, value)
    assert p.decode_get_reply(param, reply) == value
    assert p.param_size(param) == struct.calcsize(fmt)


def test_get_reply_pos_state_dio() -> None:
    reply = bytes.fromhex("0A 62") + struct.pack("<fBB", -0.5, 0x21, 0x10)
    pos, short, dio = p.decode_get_reply(0x62, reply)  # type: ignore[misc]
    assert (pos, dio) == (-0.5, 0x10)
    assert short == p.ShortState.NOT_OK | p.ShortState.RAMP_END


def test_get_reply_wrong_echo_or_length() -> None:
    with pytest.raises(p.ReplyFormatError):
        p.decode_get_reply(0x3C, bytes.fromhex("0A 41 00 00 00 00"))
    with pytest.raises(p.ReplyFormatError):
        p.decode_get_reply(0x3C, bytes.fromhex("0A 3C 00 00"))


@pytest.mark.parametrize(
    ("encode", "motion", "payload"),
    [
        (lambda: p.encode_move_ramp(5, -0.3), 0x04, struct.pack("<f", -0.3)),
        (lambda: p.encode_move_ramp(5, -0.3, True), 0x0E, struct.pack("<f", -0.3)),
        (lambda: p.encode_move_step(5, 0.2, 0.02), 0x06, struct.pack("<fH", 0.2, 20)),
        (lambda: p.encode_move_step(5, 0.2, 0.02, True), 0x10, struct.pack("<fH", 0.2, 20)),
        (lambda: p.encode_move_vel(5, 0.1), 0x07, struct.pack("<f", 0.1)),
        (lambda: p.encode_move_vel(5, 0.1, True), 0x11, struct.pack("<f", 0.1)),
    ],
)
def test_motion_frames(encode, motion: int, payload: bytes) -> None:  # type: ignore[no-untyped-def]
    arb, data = encode()
    assert arb == 0x0E5
    assert data == bytes((0x0B, motion)) + payload
    assert len(data) in (6, 8)


def test_extended_ids_are_simple_plus_ten() -> None:
    for simple, ext in [(0x04, 0x0E), (0x06, 0x10), (0x07, 0x11), (0x08, 0x12), (0x09, 0x13),
                        (0x0B, 0x15), (0x0C, 0x16), (0x0D, 0x17)]:
        assert p.Motion(simple) + 10 == p.Motion(ext)
        assert p.is_extended(ext) and not p.is_extended(simple)


@pytest.mark.parametrize("bad", [math.nan, math.inf, -math.inf, 1e39])
def test_non_finite_values_are_never_encoded(bad: float) -> None:
    with pytest.raises(ValueError):
        p.encode_move_ramp(1, bad)
    with pytest.raises(ValueError):
        p.encode_set_param(1, p.Param.ACT_FRAMPVEL, bad)


@pytest.mark.parametrize(("seconds", "ms"), [(0.001, 1), (0.0204, 20), (0.0206, 21),
                                             (65.535, 65535)])
def test_step_time_conversion(seconds: float, ms: int) -> None:
    assert p.step_time_ms(seconds) == ms


@pytest.mark.parametrize("bad", [0.0, 0.0004, -0.01, 65.536, math.nan])
def test_step_time_range(bad: float) -> None:
    with pytest.raises(ValueError):
        p.step_time_ms(bad)


def test_step_needs_time_and_ramp_takes_none() -> None:
    with pytest.raises(ValueError):
        p.encode_move(1, p.Motion.FSTEP, 0.1)
    with pytest.raises(ValueError):
        p.encode_move(1, p.Motion.FRAMP, 0.1, 0.01)


def test_pack_step_into_matches_encoder() -> None:
    buf = bytearray((0x0B, 0x10, 0, 0, 0, 0, 0, 0))
    p.pack_step_into(buf, -1.2, 35)
    assert bytes(buf) == p.encode_move_step(1, -1.2, 0.035, True)[1]


@pytest.mark.parametrize(
    ("cmd", "data"),
    [(p.Cmd.RESET, "00 00"), (p.Cmd.HOME, "01 00"), (p.Cmd.HALT, "02 00"),
     (p.Cmd.WATCHDOG, "07 00"), (p.Cmd.START_MOVE, "0F 00")],
)
def test_broadcasts(cmd: int, data: str) -> None:
    assert p.encode_broadcast(cmd) == (0x100, bytes.fromhex(data))
    assert p.encode_broadcast(cmd, dlc=1) == (0x100, bytes.fromhex(data)[:1])
    assert p.encode_watchdog_all() == (0x100, bytes.fromhex("07 00"))


# -- acknowledgements ------------------------------------------------------------------------


def test_set_ack_strictness() -> None:
    p.decode_set_ack(0x4F, bytes.fromhex("08 4F 00"), strict=False)
    with pytest.raises(p.ReplyFormatError, match="0x64"):
        p.decode_set_ack(0x4F, bytes.fromhex("08 4F 00"))
    with pytest.raises(p.ReplyFormatError):
        p.decode_set_ack(0x4F, bytes.fromhex("08 50 64"))


def test_simple_motion_ack() -> None:
    assert p.decode_motion_ack(0x04, bytes.fromhex("0B 04 64")) is None
    assert p.decode_motion_ack(0x04, bytes.fromhex("0B 04")) is None
    with pytest.raises(p.ReplyFormatError):
        p.decode_motion_ack(0x04, bytes.fromhex("0B 04 00"))
    with pytest.raises(p.ReplyFormatError):
        p.decode_motion_ack(0x04, bytes.fromhex("0B 06 64"))


def test_extended_ack_needs_eight_bytes() -> None:
    with pytest.raises(p.ReplyFormatError, match="not 8"):
        p.decode_motion_ack(0x10, bytes.fromhex("0B 10 00 00 00 00 01"))


def test_command_ack_and_matching() -> None:
    p.decode_command_ack(0x00, b"\x00")
    with pytest.raises(p.ReplyFormatError):
        p.decode_command_ack(0x01, b"\x00")
    assert p.matches(b"\x02", b"\x02\x00")
    assert p.matches(bytes.fromhex("0A 27"), bytes.fromhex("0A 27 00 00 00 00"))
    assert not p.matches(bytes.fromhex("0A 27"), bytes.fromhex("0A 3C 00 00 00 00"))
    assert not p.matches(bytes.fromhex("0B 10 00 00 00 00 14 00"), bytes.fromhex("0B 0E"))


# -- state word, short state, config, error codes ---------------------------------------------

STATE_TABLE = [  # reference §5.1, literal
    (0x00000001, "ERROR"), (0x00000002, "HOME"), (0x00000004, "HALT"),
    (0x00000008, "POWERFAULT"), (0x00000010, "TOW_ERROR"), (0x00000020, "COMM_ERROR"),
    (0x00000040, "SWR"), (0x00000080, "SW1"), (0x00000100, "SW2"),
    (0x00000200, "BRAKEACTIVE"), (0x00000400, "CURLIMIT"), (0x00000800, "MOTION"),
    (0x00001000, "RAMP_ACC"), (0x00002000, "RAMP_STEADY"), (0x00004000, "RAMP_DEC"),
    (0x00008000, "RAMP_END"), (0x00010000, "INPROGRESS"), (0x00020000, "FULLBUFFER"),
    (0x00040000, "POW_VOLT_ERR"), (0x00080000, "POW_FET_TEMP"),
    (0x00100000, "POW_WDG_TEMP"), (0x00200000, "POW_SHORTCUR"),
    (0x00400000, "POW_HALLERR"), (0x00800000, "POW_INTEGRALERR"),
    (0x01000000, "CPU_OVERLOAD"), (0x02000000, "BEYOND_HARD"),
    (0x04000000, "BEYOND_SOFT"), (0x08000000, "LOGIC_VOLT_OR_SETUP_ERR"),
]
POWER_CYCLE = {"POW_FET_TEMP", "POW_WDG_TEMP", "POW_SHORTCUR", "POW_HALLERR",
               "POW_INTEGRALERR", "CPU_OVERLOAD", "LOGIC_VOLT_OR_SETUP_ERR"}


@pytest.mark.parametrize(("bit", "name"), STATE_TABLE)
def test_every_state_bit(bit: int, name: str) -> None:
    reply = bytes.fromhex("0A 27") + struct.pack("<I", bit)
    word = p.decode_get_reply(0x27, reply)
    assert p.State(word).name == name
    assert p.state_names(word) == name
    assert p.needs_power_cycle(word) == (name in POWER_CYCLE)
    faulty = name in POWER_CYCLE | {"ERROR", "HALT", "POWERFAULT", "TOW_ERROR", "COMM_ERROR",
                                    "BEYOND_HARD", "BEYOND_SOFT", "POW_VOLT_ERR"}
    assert p.is_fault(word) == faulty
    assert (p.fault_hint(word) != "") == (faulty and name != "POWERFAULT")


def test_state_table_is_complete() -> None:
    assert sum(b for b, _ in STATE_TABLE) == 0x0FFFFFFF
    assert len(p.State) == len(STATE_TABLE)


def test_voltage_error_is_resettable_and_combined_words() -> None:
    word = 0x00040000 | 0x08 | 0x01
    assert not p.needs_power_cycle(word)
    assert p.is_fault(word)
    assert "emergency stop" in p.fault_hint(word)
    assert p.state_names(0x00080009) == "ERROR|POWERFAULT|POW_FET_TEMP"


SHORT_TABLE = [  # reference §5.2: bit value, name, libm5api expansion
    (0x01, "NOT_OK", 0x00000001), (0x02, "SWR", 0x00000040), (0x04, "SW1", 0x00000080),
    (0x08, "SW2", 0x00000100), (0x10, "MOTION", 0x00000800), (0x20, "RAMP_END", 0x00008000),
    (0x40, "INPROGRESS", 0x00010000), (0x80, "FULLBUFFER", 0x00020000),
]


@pytest.mark.parametrize(("bit", "name", "word"), SHORT_TABLE)
def test_every_short_state_bit(bit: int, name: str, word: int) -> None:
    assert p.ShortState(bit).name == name
    assert p.short_to_state(bit) == word
    assert p.state_to_short(word) == bit


def test_short_not_ok_mask_is_configurable() -> None:
    halted_not_error = 0x00000004 | 0x00008000
    assert p.state_to_short(halted_not_error) == 0x20
    assert p.state_to_short(halted_not_error, not_ok_mask=0x05) == 0x21


@pytest.mark.parametrize(
    ("name", "value"),
    [("LINEAR", 0x00020000), ("M3_COMPATIBLE", 0x00100000), ("WATCHDOG_ENABLE", 0x01000000),
     ("DISABLE_ACK", 0x04000000), ("SYNC_MOTION", 0x08000000), ("BRAKE_PRESENT", 0x08),
     ("SYNC_TRANSMIT", 0x10000000)],
)
def test_config_bits(name: str, value: int) -> None:
    assert p.Config[name] == value


def test_setup_bits_and_firmware_gates() -> None:
    assert (p.Setup.RESOLVER, p.Setup.ABSOLUTE_FEEDBACK, p.Setup.USE_CANOPEN) == (
        0x2, 0x4, 0x2000)
    # the IPA gate: > 0x3518, or strictly between 0x2518 and 0x3000
    assert p.supports_pos_state_dio(0x4638) and p.supports_pos_state_dio(0x3519)
    assert p.supports_pos_state_dio(0x2519) and p.supports_pos_state_dio(0x2FFF)
    for version in (0x3518, 0x3517, 0x3000, 0x3400, 0x2518, 0x2517):
        assert not p.supports_pos_state_dio(version)
    assert p.supports_setup_word(0x3500) and not p.supports_setup_word(0x34FF)


@pytest.mark.parametrize(
    ("code", "name"),
    [(0, "OK"), (-210, "ERRID_DEV_READTIMEOUT"), (-228, "ERRID_DEV_MODULEERROR"),
     (-229, "ERRID_DEV_WAITTIMEOUT"), (-201, "ERRID_DEV_FUNCTIONNOTAVAILABLE"),
     (-203, "ERRID_DEV_NODEVICENAME")],
)
def test_api_error_codes(code: int, name: str) -> None:
    assert p.api_error_name(code) == name


def test_api_error_code_ranges() -> None:
    assert p.api_error_name(-222).startswith("ERRID_DEV_(EMS")
    assert p.api_error_name(-305) == "ERRID_MOD"
    assert p.api_error_name(-999) == "unknown(-999)"
    assert "SocketCAN" in p.api_error_name(1)


def test_describe_request() -> None:
    assert p.describe_request(bytes.fromhex("0A 27")) == "GET ACT_STATE (0x27)"
    assert p.describe_request(bytes.fromhex("0B 10 00 00 00 00 14 00")) == (
        "MOVE FSTEP_EXT (0x10)")
    assert p.describe_request(b"\x00") == "RESET"


@given(st.floats(min_value=-1e6, max_value=1e6, allow_nan=False))
def test_position_round_trip_is_float32(x: float) -> None:
    _, data = p.encode_move_ramp(1, x, extended=True)
    (expected,) = struct.unpack("<f", struct.pack("<f", x))
    ack = p.decode_motion_ack(0x0E, data[:2] + data[2:6] + b"\x00\x00")
    assert ack is not None and ack.position == expected


@given(st.integers(min_value=0, max_value=0xFFFFFFFF))
def test_state_word_round_trip(word: int) -> None:
    reply = bytes.fromhex("0A 27") + struct.pack("<I", word)
    assert p.decode_get_reply(0x27, reply) == word


@pytest.mark.parametrize(("name", "value"), [
    ("SW1_ENABLED", 0x800), ("SW1_LOW_ACTIVE", 0x1000), ("SW1_EQ_POSLIMIT", 0x2000),
    ("SW2_ENABLED", 0x4000), ("SW2_LOW_ACTIVE", 0x8000), ("SW2_EQ_POSLIMIT", 0x10000)])
def test_limit_switch_config_bits(name: str, value: int) -> None:
    """libm5api's m5apiw32.h and KTH's powercube_defines.h (reference §5.3)."""
    assert p.Config[name] == value
