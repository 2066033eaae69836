"""The Arm seam over the simulated arm: start, read, a 10 s cyclic stream, halt, gripper."""

from __future__ import annotations

import dataclasses
import time
from collections.abc import Iterator

import numpy as np
import pytest

from hardware.powercube import protocol as p
from hardware.powercube.arm import ArmConfig, ArmState
from hardware.powercube.driver import DriverOptions
from hardware.powercube.errors import ArmHalted, CommandError, GripperLimitError
from hardware.powercube.sim import SimulatedArmSession, start_simulated_arm

S = p.State
#: recovery waits off on the wall clock (their order and length: test_recovery_timing)
CONFIG = ArmConfig(options=DriverOptions(timeout=0.25, halt_wait=0.0, reset_wait=0.0),
                   rate_hz=100.0)


@pytest.fixture
def session() -> Iterator[SimulatedArmSession]:
    s = start_simulated_arm(config=CONFIG)
    yield s
    s.close()


def test_start_prepares_the_arm(session: SimulatedArmSession) -> None:
    sim, arm = session.sim, session.arm
    assert sim.snapshot(6).state & S.HOME  # the gripper was homed (thesis Appendix 1)
    assert not sim.snapshot(6).state & S.ERROR
    for m in (1, 2, 3, 4, 5, 6):  # SYNC_MOTION off unless asked (IPA, KTH; issue 14)
        assert not sim.snapshot(m).act_config & p.Config.SYNC_MOTION
    state = arm.read()
    assert isinstance(state, ArmState)
    assert state.q.shape == (5,) and state.ok and not state.moving
    assert all(f & p.ShortState.RAMP_END for f in state.flags)
    assert sim.forbidden_frames() == []
    assert arm.driver is not None and arm.driver.limits[1].max_vel == 0.42


def test_ten_second_cyclic_stream(session: SimulatedArmSession) -> None:
    sim, arm = session.sim, session.arm
    dt = 0.01
    amp = np.array([0.2, 0.15, -0.15, 0.1, 0.3])
    t0 = time.monotonic()
    errors = []
    last_cmd = np.zeros(5)
    cycles = 0
    next_t = t0
    last = t0
    t_cmd = 0.0
    while True:
        now = time.monotonic()
        if now - t0 >= 10.0:
            break
        elapsed = max(now - last, 1e-4) if cycles else dt
        last = now
        # the trajectory advances by at most 50 ms per cycle, as a loop whose guard holds
        # the command through a stall would; dt is the real cycle time
        t_cmd += min(elapsed, 0.05)
        q = amp * np.sin(2 * np.pi * 0.2 * t_cmd)  # ≤ 0.38 rad/s, inside the 0.42/0.44 limits
        state = arm.send(q, elapsed)
        assert state.q.shape == (5,) and state.ok
        errors.append(np.abs(state.q - last_cmd).max())
        last_cmd = q
        cycles += 1
        next_t += dt
        time.sleep(max(0.0, next_t - time.monotonic()))
    drv = arm.driver
    assert drv is not None and drv.halted is None
    assert cycles >= 800  # 100 Hz minus the odd stall of a loaded machine
    err = np.array(errors[5:])
    assert np.sqrt(np.mean(err**2)) < 0.02 and err.max() < 0.1
    # the host stops: the modules stop by themselves after at most ~two step times
    assert sim.wait_for(
        lambda s: all(not s.snapshot(j).state & S.MOTION for j in range(1, 6)), timeout=2.0)
    final = arm.read().q
    assert np.abs(final - last_cmd).max() < 0.01
    assert sim.forbidden_frames() == []


def test_bad_input_halts(session: SimulatedArmSession) -> None:
    arm = session.arm
    with pytest.raises(CommandError, match="needs 5 joint values"):
        arm.send(np.zeros(6), 0.01)
    assert session.sim.wait_for(lambda s: s.all_halted())
    with pytest.raises(ArmHalted):
        arm.send(np.zeros(5), 0.01)
    arm.recover()
    arm.send(np.zeros(5), 0.01)


def test_halt_with_reason(session: SimulatedArmSession) -> None:
    arm = session.arm
    arm.send(np.zeros(5), 0.01)
    arm.halt("deadman released")
    assert session.sim.wait_for(lambda s: s.all_halted())
    with pytest.raises(ArmHalted, match="deadman released"):
        arm.send(np.zeros(5), 0.01)


def test_blocking_cut(session: SimulatedArmSession) -> None:
    sim, arm = session.sim, session.arm
    arm.gripper.cut()
    frames = [d for a, d in list(sim.received) if a == 0x0E6 and d[:2] == b"\x0b\x04"]
    import struct

    assert frames[-2:] == [bytes.fromhex("0B 04") + struct.pack("<f", 0.001),
                           bytes.fromhex("0B 04") + struct.pack("<f", 0.060)]
    assert arm.gripper.position() == pytest.approx(0.060, abs=1e-6)
    assert not sim.snapshot(6).state & S.ERROR


def test_non_blocking_cut_advances_with_the_loop(session: SimulatedArmSession) -> None:
    arm = session.arm
    arm.gripper.move(0.03)
    arm.gripper.wait()
    arm.gripper.cut(wait=False)
    assert arm.gripper.cutting
    deadline = time.monotonic() + 10.0
    closed_seen = False
    while arm.gripper.cutting and time.monotonic() < deadline:
        arm.send(np.zeros(5), 0.01)
        closed_seen |= session.sim.snapshot(6).position < 0.0015
        time.sleep(0.01)
    assert not arm.gripper.cutting and closed_seen
    assert arm.gripper.position() == pytest.approx(0.060, abs=1e-6)


def test_gripper_below_minimum_refused(session: SimulatedArmSession) -> None:
    before = len(session.sim.received)
    with pytest.raises(GripperLimitError, match=r"1.0 mm"):
        session.arm.gripper.move(0.0008)
    assert len(session.sim.received) == before


def test_move_joints_synchronised(session: SimulatedArmSession) -> None:
    arm = session.arm
    arm.move_joints(np.array([0.05, -0.05, 0.0, 0.02, 0.0]))
    assert arm.read().q == pytest.approx([0.05, -0.05, 0.0, 0.02, 0.0], abs=1e-6)


def test_arm_without_gripper() -> None:
    config = dataclasses.replace(CONFIG, gripper_id=None)
    with start_simulated_arm(config=config) as s:
        assert s.arm.read().q.shape == (5,)
        with pytest.raises(Exception, match="no gripper"):
            _ = s.arm.gripper


def test_config_validation() -> None:
    with pytest.raises(CommandError, match="joint limits"):
        ArmConfig(joint_ids=(1, 2))
