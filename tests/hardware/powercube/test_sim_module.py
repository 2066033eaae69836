"""The simulated module alone, on an explicit clock (deterministic): replies and dynamics."""

from __future__ import annotations

import math
import struct

import pytest

from hardware.powercube import protocol as p
from hardware.powercube.sim import ModuleSpec, SimModule, thesis_arm_specs

S = p.State


def rotary(**kw: object) -> SimModule:
    spec = ModuleSpec(module_id=3, min_pos=-2.0, max_pos=2.0, max_vel=0.5, max_acc=1.0,
                      ramp_vel=0.5, ramp_acc=1.0, **kw)  # type: ignore[arg-type]
    return SimModule(spec, now=0.0)


def gripper() -> SimModule:
    return SimModule(thesis_arm_specs((1, 2, 3, 4, 5), 6)[-1], now=0.0)


def get(m: SimModule, param: int, now: float) -> float | int:
    reply = m.handle(bytes((0x0A, param)), now)
    assert reply is not None
    return p.decode_get_reply(param, reply)  # type: ignore[return-value]


def test_get_and_set_replies() -> None:
    m = rotary()
    assert m.handle(bytes.fromhex("0A 1D"), 0.0) == bytes.fromhex("0A 1D") + struct.pack(
        "<H", 0x4638)
    assert get(m, 0x27, 0.0) == S.HOME | S.RAMP_END
    assert m.handle(bytes.fromhex("08 4F") + struct.pack("<f", 0.25), 0.0) == bytes.fromhex(
        "08 4F 64")
    assert get(m, 0x4F, 0.0) == 0.25
    assert m.handle(bytes.fromhex("0A 99"), 0.0) is None  # unknown parameter: no reply


def test_forbidden_writes_are_recorded_and_refused() -> None:
    m = rotary()
    assert m.handle(bytes.fromhex("08 22 00"), 0.0) == bytes.fromhex("08 22 00")
    assert m.handle(b"\x10", 0.0) == b"\x10"
    assert m.forbidden == [bytes.fromhex("08 22 00"), b"\x10"]
    m.handle_broadcast(bytes.fromhex("09 01"), 0.0)
    assert m.forbidden[-1] == bytes.fromhex("09 01")


def test_trapezoidal_ramp() -> None:
    m = rotary()
    ack = m.handle(bytes.fromhex("0B 0E") + struct.pack("<f", 1.0), 0.0)
    # position before the move, short state MOTION (the move was accepted), DIO 0
    assert ack == bytes.fromhex("0B 0E") + struct.pack("<fBB", 0.0, 0x10, 0)
    # v = 0.5, a = 1.0: accelerate 0.5 s (0.125 rad), cruise 1.5 s, decelerate 0.5 s
    m.advance(0.25)
    assert m.x == pytest.approx(0.5 * 1.0 * 0.25**2, abs=2e-3)
    assert m.word & S.RAMP_ACC and m.word & S.MOTION
    m.advance(1.0)
    assert m.v == pytest.approx(0.5)
    assert m.word & S.RAMP_STEADY
    m.advance(2.25)
    assert m.word & S.RAMP_DEC and 0.9 < m.x < 1.0
    m.advance(2.6)
    assert m.x == 1.0 and m.v == 0.0
    assert m.word & S.RAMP_END and not m.word & S.MOTION


def test_ramp_uses_the_tighter_of_ramp_and_max_velocity() -> None:
    m = rotary()
    m.handle(bytes.fromhex("08 4F") + struct.pack("<f", 5.0), 0.0)
    m.handle(bytes.fromhex("0B 04") + struct.pack("<f", -1.0), 0.0)
    peak = 0.0
    for k in range(1, 300):
        m.advance(k * 0.01)
        peak = max(peak, abs(m.v))
    assert peak == pytest.approx(0.5, abs=1e-6)
    assert m.x == -1.0


def test_step_move_and_buffering() -> None:
    m = rotary()
    m.handle(bytes.fromhex("0B 10") + struct.pack("<fH", 0.1, 400), 0.0)
    assert m.word & S.INPROGRESS
    m.advance(0.2)
    assert m.x == pytest.approx(0.05, abs=1e-9)
    reply = m.handle(bytes.fromhex("0B 10") + struct.pack("<fH", 0.15, 100), 0.2)
    assert reply is not None and struct.unpack_from("<f", reply, 2)[0] == pytest.approx(0.05)
    assert reply[6] & p.ShortState.INPROGRESS
    assert m.word & S.FULLBUFFER  # buffered behind the running step (reference §4.2)
    m.advance(0.402)
    assert 0.1 <= m.x <= 0.1015 and not m.word & S.FULLBUFFER
    m.advance(0.51)
    assert m.x == pytest.approx(0.15, abs=1e-6) and not m.word & S.MOTION


def test_step_speed_is_bounded_by_max_velocity() -> None:
    m = rotary()
    m.handle(bytes.fromhex("0B 06") + struct.pack("<fH", 1.0, 100), 0.0)
    m.advance(1.0)
    assert m.x == pytest.approx(0.5, abs=1e-6)


def test_velocity_mode_runs_into_the_soft_limit() -> None:
    m = rotary()
    m.handle(bytes.fromhex("0B 07") + struct.pack("<f", 0.5), 0.0)
    m.advance(2.0)
    assert 0.7 < m.x < 1.0 and m.word & S.MOTION
    m.advance(6.0)
    assert m.x == 2.0 and m.v == 0.0
    assert m.word & S.BEYOND_SOFT and m.word & S.ERROR and m.word & S.HALT


def test_errors_latch_until_reset() -> None:
    m = rotary()
    m.inject_fault(int(S.TOW_ERROR))
    ack = m.handle(bytes.fromhex("0B 0E") + struct.pack("<f", 1.0), 0.0)
    assert ack is not None and ack[6] & p.ShortState.NOT_OK
    m.advance(1.0)
    assert m.x == 0.0  # the motion command was ignored
    assert m.handle(b"\x00", 1.0) == b"\x00"
    assert m.word == S.HOME | S.RAMP_END


def test_halt_latches_until_reset() -> None:
    m = rotary()
    m.handle(bytes.fromhex("0B 07") + struct.pack("<f", 0.2), 0.0)
    assert m.handle(b"\x02", 0.5) == b"\x02"
    assert m.word & S.HALT and m.v == 0.0
    m.handle(bytes.fromhex("0B 07") + struct.pack("<f", 0.2), 0.5)
    m.advance(1.0)
    assert m.v == 0.0
    m.handle_broadcast(bytes.fromhex("00 00"), 1.0)
    assert not m.word & S.HALT


def test_power_fault_survives_reset() -> None:
    m = rotary()
    m.inject_fault(int(S.POW_FET_TEMP))
    assert m.word & S.POWERFAULT
    m.handle(b"\x00", 0.0)
    assert m.word & S.ERROR and m.word & S.POW_FET_TEMP
    m.power_cycle(1.0)
    assert not m.word & S.ERROR


def test_short_state_not_ok_reading_is_configurable() -> None:
    m = rotary(not_ok_mask=int(S.ERROR | S.HALT))
    m.handle(b"\x02", 0.0)
    ack = m.handle(bytes.fromhex("0B 0E") + struct.pack("<f", 0.0), 0.0)
    assert ack is not None and ack[6] & p.ShortState.NOT_OK


def test_sync_motion_waits_for_start_broadcast() -> None:
    m = rotary()
    m.handle(bytes.fromhex("08 39") + struct.pack("<I", 0x08000000), 0.0)
    m.handle(bytes.fromhex("0B 04") + struct.pack("<f", 0.5), 0.0)
    m.advance(1.0)
    assert m.x == 0.0
    m.handle_broadcast(b"\x0f", 1.0)  # DLC 1 (KTH) as well as 2 (libm5api)
    m.advance(3.0)
    assert m.x == 0.5


def test_gripper_homing_and_real_minimum() -> None:
    g = gripper()
    assert not g.word & S.HOME
    g.handle(bytes.fromhex("0B 04") + struct.pack("<f", 0.02), 0.0)
    assert g.word & S.ERROR  # motion before homing refused (simulator choice)
    g.handle(b"\x00", 0.0)
    g.handle(b"\x01", 0.0)
    assert g.word & S.MOTION
    g.advance(2.0)
    assert g.word & S.HOME and g.word & S.RAMP_END and g.x == 0.0
    g.handle(bytes.fromhex("0B 04") + struct.pack("<f", 0.03), 2.0)
    g.advance(4.0)
    assert g.x == pytest.approx(0.03)
    # below the real minimum of 1.0 mm: error that needs a power cycle (thesis Appendix 1)
    g.handle(bytes.fromhex("0B 04") + struct.pack("<f", 0.0005), 4.0)
    g.advance(6.0)
    assert g.word & S.ERROR and p.needs_power_cycle(int(g.word))
    assert g.x >= 0.0009
    g.handle(b"\x00", 6.0)
    assert p.needs_power_cycle(int(g.word))


def test_watchdog_halts_when_not_served() -> None:
    m = rotary(watchdog_timeout=0.1)
    m.handle(bytes.fromhex("08 39") + struct.pack("<I", 0x01000000), 0.0)
    m.handle_broadcast(b"\x07\x00", 0.05)
    m.advance(0.12)
    assert not m.word & S.HALT
    m.advance(0.2)
    assert m.word & S.HALT


def test_nan_motion_is_ignored() -> None:
    m = rotary()
    m.handle(bytes.fromhex("0B 04") + struct.pack("<f", math.nan), 0.0)
    m.advance(1.0)
    assert m.x == 0.0 and not m.word & S.ERROR
