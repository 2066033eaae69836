"""The frame decoder on hand-built frames (protocol reference §2, §4, §6)."""

from __future__ import annotations

import math
import struct

import pytest

from hardware.powercube import protocol as p
from modelctl.monitor.decoder import CommandDecoder, Mode

IDS = (1, 2, 3)


def _ack(module: int, motion: int, pos: float, short: int = 0) -> tuple[int, bytes]:
    return p.ID_ACK + module, bytes((0x0B, motion)) + struct.pack("<fBB", pos, short, 0)


def _sync_config(dec: CommandDecoder, sync: bool) -> None:
    word = int(p.Config.SYNC_MOTION) if sync else 0
    for j in IDS:
        dec.decode(*p.encode_set_param(j, p.Param.ACT_CONFIG, word))


def test_step_frame_sets_target_and_time_and_completes_without_sync() -> None:
    dec = CommandDecoder(IDS)
    arb, data = p.encode_move_step(2, 0.5, 0.02, extended=True)
    assert data == bytes.fromhex("0b10 0000003f 1400")
    assert dec.decode(arb, data) is True  # sync state never seen: judged at its frame
    assert dec.mode[1] is Mode.STEP
    assert dec.target[1] == 0.5 and dec.step_time[1] == pytest.approx(0.020)
    assert dec.fresh == [False, True, False] and dec.commands == 1 and dec.last == 1


def test_sync_modules_complete_when_all_have_a_command_or_at_start_broadcast() -> None:
    dec = CommandDecoder(IDS)
    _sync_config(dec, True)
    assert dec.sync == [True, True, True]
    assert not dec.decode(*p.encode_move_step(1, 0.1, 0.02, extended=True))
    assert not dec.decode(*p.encode_move_step(2, 0.2, 0.02, extended=True))
    assert dec.decode(*p.encode_move_step(3, 0.3, 0.02, extended=True))  # all three fresh
    dec.mark_judged()
    assert dec.judged == [pytest.approx(0.1), pytest.approx(0.2), pytest.approx(0.3)]
    assert not dec.decode(*p.encode_start_motion_all())  # nothing new since the judgement
    assert not dec.decode(*p.encode_move_step(1, 0.15, 0.02, extended=True))
    assert dec.decode(*p.encode_start_motion_all())  # one module got a new command
    assert dec.starts == 2


def test_sync_read_back_from_a_get_reply() -> None:
    dec = CommandDecoder(IDS)
    word = int(p.Config.SYNC_MOTION | p.Config.ABSOLUTE_FEEDBACK)
    dec.decode(p.ID_ACK + 3, bytes((0x0A, p.Param.ACT_CONFIG)) + struct.pack("<I", word))
    assert dec.sync == [None, None, True]
    dec.decode(*p.encode_set_param(3, p.Param.ACT_CONFIG, 0))
    assert dec.sync[2] is False


def test_acks_and_position_reads_give_the_measured_position() -> None:
    dec = CommandDecoder(IDS)
    dec.decode(p.ID_ACK + 1, bytes((0x0A, p.Param.ACT_FPOS)) + struct.pack("<f", -0.25))
    dec.decode(p.ID_ACK + 2, bytes((0x0A, p.Param.ACT_FPOSSTATEDIO))
               + struct.pack("<fBB", 0.75, 0x20, 0))
    assert dec.measured[:2] == [-0.25, 0.75] and math.isnan(dec.measured[2])
    assert dec.position(0, 0.0) == -0.25  # no command yet: it holds its measured position
    dec.decode(*p.encode_move_step(1, 0.5, 0.05, extended=True))
    assert not dec.ack_fresh[0]
    dec.decode(*_ack(1, p.Motion.FSTEP_EXT, -0.125))
    assert dec.ack_fresh[0] and dec.measured[0] == -0.125
    assert dec.position(0, 0.0) == 0.5  # the commanded target, not the measured position


def test_ramp_velocity_and_unjudgeable_motions() -> None:
    dec = CommandDecoder(IDS)
    dec.decode(*p.encode_set_param(1, p.Param.ACT_FRAMPVEL, 0.25))
    dec.decode(*p.encode_move_ramp(1, 1.0, extended=True))
    assert dec.mode[0] is Mode.RAMP and dec.target[0] == 1.0 and dec.ramp_vel[0] == 0.25
    dec.decode(*p.encode_move_vel(2, -0.3))
    assert dec.mode[1] is Mode.VELOCITY and dec.velocity[1] == pytest.approx(-0.3)
    assert dec.decode(p.ID_PUT + 3, bytes((0x0B, p.Motion.FCUR)) + struct.pack("<f", 1.0))
    assert dec.mode[2] is Mode.UNJUDGEABLE


def test_halt_ignores_motion_until_reset() -> None:
    dec = CommandDecoder(IDS)
    dec.decode(*p.encode_move_step(1, 0.5, 0.02))
    dec.decode(*p.encode_broadcast(p.Cmd.HALT))
    assert dec.halted == [True, True, True] and dec.mode[0] is Mode.NONE
    assert not dec.decode(*p.encode_move_step(1, 0.6, 0.02))
    assert dec.ignored_while_halted == 1 and math.isnan(dec.target[0])
    dec.decode(*p.encode_reset(1))  # unicast reset clears module 1 only
    assert dec.halted == [False, True, True]
    assert dec.decode(*p.encode_move_step(1, 0.6, 0.02))
    dec.decode(*p.encode_halt(1))
    assert dec.halted[0] and dec.halts == 2
    dec.decode(*p.encode_broadcast(p.Cmd.RESET, dlc=1))
    assert dec.halted == [False, False, False] and dec.resets == 2


def test_other_modules_and_malformed_frames_are_counted_not_used() -> None:
    dec = CommandDecoder(IDS)
    assert not dec.decode(*p.encode_move_step(6, 0.01, 0.02))  # the gripper
    assert not dec.decode(p.ID_PUT + 1, bytes((0x0B, p.Motion.FSTEP)))  # too short
    assert not dec.decode(p.ID_PUT + 1, bytes((0x0B, 0x06, 0, 0, 0, 0)))  # step without time
    assert not dec.decode(0x7FF, b"\x00")
    assert dec.foreign == 2 and dec.malformed == 2 and dec.commands == 0
    assert dec.frames == 4


def test_bad_module_ids_are_refused() -> None:
    with pytest.raises(ValueError):
        CommandDecoder(())
    with pytest.raises(ValueError):
        CommandDecoder((1, 1))
    with pytest.raises(ValueError):
        CommandDecoder((0, 2))


def test_velocity_mode_position_advances_with_bus_time() -> None:
    dec = CommandDecoder(IDS)
    dec.decode(*p.encode_move_vel(1, 0.2, extended=True), t=10.0)
    assert math.isnan(dec.position(0, 10.0))  # no reported position yet
    dec.decode(*_ack(1, p.Motion.FVEL_EXT, 0.5), t=10.001)
    assert dec.position(0, 10.001) == pytest.approx(0.5)
    assert dec.position(0, 10.001, horizon=0.05) == pytest.approx(0.5 + 0.2 * 0.05)
    assert dec.position(0, 12.001, horizon=0.05) == pytest.approx(0.5 + 0.2 * 2.05)
    # a later position read restarts the estimate from there
    dec.decode(p.ID_ACK + 1, bytes((0x0A, p.Param.ACT_FPOS)) + struct.pack("<f", 0.9), t=12.0)
    assert dec.position(0, 12.5) == pytest.approx(0.9 + 0.2 * 0.5)
