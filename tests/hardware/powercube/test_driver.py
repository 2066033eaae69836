"""The driver against the simulated arm on the python-can virtual bus (real wire protocol)."""

from __future__ import annotations

import math
import struct

import numpy as np
import pytest

from hardware.powercube import protocol as p
from hardware.powercube.cyclic import CyclicStep
from hardware.powercube.driver import DriverOptions, PowerCube
from hardware.powercube.errors import (
    ArmHalted,
    CommandError,
    GripperLimitError,
    LimitError,
    ReplyTimeout,
)
from hardware.powercube.sim import SimulatedArm

S = p.State


def frames_to(sim: SimulatedArm, arb: int) -> list[bytes]:
    return [d for a, d in list(sim.received) if a == arb]


def test_appendix1_sequence(sim: SimulatedArm, channel: str, options: DriverOptions) -> None:
    """Thesis Appendix 1: open "ESD:2,1000"-style, configure sync motion on modules 1 and 2,
    resetAll, movePos(1, PI/6), movePos(2, PI/4), startMotionAll, wait until the modules
    stop moving, home and wait for the gripper, reset it, resetAll, close."""
    PI = 3.14  # the thesis's #define
    cube = PowerCube.open(f"VIRTUAL:{channel},1000", [1, 2, 3, 4, 5, 6],
                          options=options)
    assert cube.bitrate == 1_000_000
    assert cube.is_gripper(6) and not cube.is_gripper(1)
    for m in (1, 2):
        cube.set_sync_motion(m, True)
        assert cube.config(m) & p.Config.SYNC_MOTION
    cube.reset_all()
    cube.move_pos(1, PI / 6)
    cube.move_pos(2, PI / 4)
    # synchronised: nothing moves before the start broadcast
    assert sim.snapshot(1).position == 0.0 and sim.snapshot(2).position == 0.0
    cube.start_motion_all()
    assert cube.state(1) & S.MOTION
    words = cube.wait_motion_end([1, 2], timeout=20.0)
    assert all(not w & S.MOTION for w in words)
    (pi6,) = struct.unpack("<f", struct.pack("<f", PI / 6))
    (pi4,) = struct.unpack("<f", struct.pack("<f", PI / 4))
    assert cube.position(1) == pytest.approx(pi6, abs=1e-6)
    assert cube.position(2) == pytest.approx(pi4, abs=1e-6)
    # the wire: ramp moves as 0B 04 <f32> to 0x0E1/0x0E2 and 0F 00 on 0x100
    assert bytes.fromhex("0B 04") + struct.pack("<f", PI / 6) in frames_to(sim, 0x0E1)
    assert bytes.fromhex("0B 04") + struct.pack("<f", PI / 4) in frames_to(sim, 0x0E2)
    assert bytes.fromhex("0F 00") in frames_to(sim, 0x100)
    # the gripper: home, wait while it moves, reset
    assert not cube.state(6) & S.HOME
    cube.home(6)
    assert cube.state(6) & S.MOTION
    cube.wait_motion_end([6], timeout=10.0)
    assert cube.state(6) & S.HOME
    cube.reset(6)
    cube.reset_all()
    cube.close()
    assert sim.forbidden_frames() == []


def test_probe_reads_limits_without_writing_them(cube: PowerCube, sim: SimulatedArm) -> None:
    assert cube.info[1].version == 0x4638
    assert cube.info[6].is_linear
    assert cube.info[2].module_limits.max_pos == pytest.approx(2.0)
    # host limits: gripper clamped to 1 … 60 mm
    assert cube.limits[6].min_pos == 0.001 and cube.limits[6].max_pos == 0.060
    assert cube.read_limits(3).max_vel == pytest.approx(0.66)
    writes = [d for a, d in list(sim.received) if d[:1] == b"\x08"]
    assert writes == []


def test_move_ramp_sends_three_checked_frames(cube: PowerCube, sim: SimulatedArm) -> None:
    cube.move_ramp(1, 0.1, 0.2, 0.5)
    assert frames_to(sim, 0x0E1)[-3:] == [
        bytes.fromhex("08 4F") + struct.pack("<f", 0.2),
        bytes.fromhex("08 50") + struct.pack("<f", 0.5),
        bytes.fromhex("0B 04") + struct.pack("<f", 0.1),
    ]
    cube.wait_motion_end([1], timeout=10.0)
    assert cube.position(1) == pytest.approx(0.1, abs=1e-6)


def test_ramp_velocity_is_clamped_to_the_limit(cube: PowerCube, sim: SimulatedArm) -> None:
    cube.set_ramp_vel(1, 5.0)
    assert frames_to(sim, 0x0E1)[-1] == bytes.fromhex("08 4F") + struct.pack("<f", 0.66)
    assert cube.stats.clamped == 1


def test_extended_moves_and_velocity_mode(cube: PowerCube, sim: SimulatedArm) -> None:
    ack = cube.move_step_extended(3, 0.02, 0.2)
    assert ack.position == 0.0 and ack.short_state & p.ShortState.INPROGRESS
    cube.wait_motion_end([3], timeout=5.0)
    assert cube.position(3) == pytest.approx(0.02, abs=1e-6)
    ack = cube.move_vel_extended(4, 0.1)
    assert ack.short_state & p.ShortState.MOTION
    assert frames_to(sim, 0x0E4)[-1] == bytes.fromhex("0B 11") + struct.pack("<f", 0.1)
    cube.move_vel(4, 0.0)
    cube.wait_motion_end([4], timeout=5.0)
    cube.halt(4)
    assert cube.state(4) & S.HALT
    cube.reset(4)
    assert not cube.state(4) & S.HALT


def test_step_faster_than_the_velocity_limit_is_refused(cube: PowerCube) -> None:
    with pytest.raises(LimitError, match="velocity limit"):
        cube.move_step(1, 0.5, 0.1)


@pytest.mark.parametrize("opening", [0.0009, 0.0, -0.01, 0.0601, math.nan])
def test_gripper_minimum_is_enforced_before_sending(cube: PowerCube, sim: SimulatedArm,
                                                    opening: float) -> None:
    before = len(sim.received)
    with pytest.raises((GripperLimitError, CommandError)):
        cube.move_ramp(6, opening, 0.02, 0.1)
    with pytest.raises((GripperLimitError, CommandError)):
        cube.move_pos(6, opening)
    assert len(sim.received) == before
    assert cube.halted is None  # refused input on a direct call does not halt


def test_gripper_error_message_names_the_problem(cube: PowerCube) -> None:
    with pytest.raises(GripperLimitError, match=r"0\.50 mm refused before sending.*1\.0 … 60\.0"):
        cube.move_pos(6, 0.0005)


def test_joint_limits_refused(cube: PowerCube, sim: SimulatedArm) -> None:
    before = len(sim.received)
    with pytest.raises(LimitError, match="outside the limits"):
        cube.move_pos(2, 2.5)
    with pytest.raises(CommandError, match="not one of"):
        cube.move_pos(9, 0.0)
    assert len(sim.received) == before


def test_halt_all_latches_until_recover(cube: PowerCube, sim: SimulatedArm) -> None:
    cube.halt_all("operator stop")
    assert sim.wait_handled(sim.frames_handled)  # ordered bus: the broadcast is handled next
    assert cube.state(1) & S.HALT
    with pytest.raises(ArmHalted, match=r"operator stop.*recover"):
        cube.move_pos(1, 0.1)
    cube.recover()
    assert cube.halted is None
    assert not cube.state(1) & S.HALT
    cube.move_pos(1, 0.01)


def test_rate_warning(cube: PowerCube) -> None:
    assert cube.rate_warning(100.0, 5) is None
    text = cube.rate_warning(600.0, 5)
    assert text is not None and "1000 kbit/s" in text


def test_missing_module_at_open(sim: SimulatedArm, channel: str, options: DriverOptions
                                ) -> None:
    with pytest.raises(ReplyTimeout, match=r"module 9 did not answer GET DEF_VERSION \(0x1D\)"):
        PowerCube.open(f"VIRTUAL:{channel},1000", [1, 9], options=options)


def test_cyclic_command_frames(cube: PowerCube, sim: SimulatedArm) -> None:
    cyc = CyclicStep(cube, [1, 2, 3, 4, 5], horizon=0.01)
    q = np.array([0.001, -0.001, 0.0, 0.0005, 0.0])
    cyc.send(q, 0.01)
    for j, v in zip(range(1, 6), q, strict=True):
        assert frames_to(sim, 0x0E0 + j)[-1] == bytes.fromhex("0B 10") + struct.pack(
            "<fH", v, 20)
    cube.state(1)  # ordered bus: the (unanswered) start broadcast was handled before this
    assert frames_to(sim, 0x100)[-1] == bytes.fromhex("0F 00")
    assert cyc.position.shape == (5,) and (cyc.short_state & p.ShortState.NOT_OK == 0).all()


def test_cyclic_refuses_steps_beyond_the_velocity_limit(cube: PowerCube, sim: SimulatedArm
                                                         ) -> None:
    """Nothing but the judged configuration is sent: a step the velocity limit forbids is
    refused and halts the arm (it used to be clipped into a configuration nobody judged)."""
    cyc = CyclicStep(cube, [1, 2, 3, 4, 5], horizon=0.01)
    cyc.prime()
    # host limit of module 1 is its own 0.66 rad/s here: dt = 10 ms → 0.0066 rad allowed
    cyc.send(np.array([0.0066, 0.0, 0.0, 0.0, 0.0]), 0.01)
    (sent,) = struct.unpack_from("<f", frames_to(sim, 0x0E1)[-1], 2)
    assert sent == pytest.approx(0.0066, rel=1e-6)
    before = len(frames_to(sim, 0x0E1))
    with pytest.raises(LimitError, match=r"module 1 \+0\.00700 \(allowed ±0\.00660\)"):
        cyc.send(np.array([0.0136, 0.0, 0.0, 0.0, 0.0]), 0.01)
    assert len(frames_to(sim, 0x0E1)) == before and cube.halted is not None
    assert cube.stats.clamped == 0


def test_cyclic_restarts_from_the_arm_after_another_move(cube: PowerCube, sim: SimulatedArm
                                                         ) -> None:
    """After a ramp move of a joint the cyclic command starts from where the joints are,
    not from its own stale last target."""
    cyc = CyclicStep(cube, [1, 2, 3, 4, 5], horizon=0.01)
    cyc.send(np.zeros(5), 0.01)
    cube.move_ramp(1, 0.1, 0.3, 0.8)
    cube.wait_motion_end([1], timeout=10.0)
    cyc.send(np.array([0.1, 0.0, 0.0, 0.0, 0.0]), 0.01)  # 0.1 from the old target: fine now
    assert cube.halted is None


@pytest.mark.parametrize(
    ("q", "match"),
    [(np.zeros(4), "needs 5 joint values"), (np.array([0, 0, math.nan, 0, 0.0]), "NaN"),
     (np.array([0, 2.5, 0, 0, 0.0]), "outside the host limits")],
)
def test_cyclic_bad_input_halts_and_sends_nothing(cube: PowerCube, sim: SimulatedArm,
                                                  q: np.ndarray, match: str) -> None:
    cyc = CyclicStep(cube, [1, 2, 3, 4, 5])
    cyc.prime()
    steps_before = sum(len(frames_to(sim, 0x0E0 + j)) for j in range(1, 6))
    with pytest.raises(CommandError, match=match):
        cyc.send(q, 0.01)
    assert cube.halted is not None
    assert sum(len(frames_to(sim, 0x0E0 + j)) for j in range(1, 6)) == steps_before
    cube.state(1)  # ordered bus: the HALT broadcast was handled before this reply
    assert all(sim.snapshot(m).state & S.HALT for m in range(1, 7))
    with pytest.raises(ArmHalted):
        cyc.send(np.zeros(5), 0.01)


def test_cyclic_bad_dt(cube: PowerCube) -> None:
    cyc = CyclicStep(cube, [1, 2, 3, 4, 5])
    with pytest.raises(CommandError, match="dt"):
        cyc.send(np.zeros(5), -0.01)
