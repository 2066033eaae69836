"""Every injected fault is detected, reported with the right error, and leaves the arm
halted (every module's HALT bit set in the simulator); transient faults that the one retry
absorbs are reported (warning, counters) and do not halt."""

from __future__ import annotations

import logging
import re

import numpy as np
import pytest

from hardware.powercube import protocol as p
from hardware.powercube.cyclic import CyclicStep
from hardware.powercube.driver import PowerCube
from hardware.powercube.errors import (
    ArmHalted,
    BusError,
    LateReply,
    ModuleFault,
    NeedsPowerCycle,
    ReplyTimeout,
)
from hardware.powercube.sim import SimulatedArm

S = p.State
JOINTS = [1, 2, 3, 4, 5]


def stream(cyc: CyclicStep, cycles: int, dt: float = 0.01) -> None:
    for k in range(cycles):
        q = np.full(5, 0.02 * np.sin(0.05 * k))
        cyc.send(q, dt)


def assert_halted(cube: PowerCube, sim: SimulatedArm) -> None:
    assert cube.halted is not None
    assert sim.wait_for(SimulatedArm.all_halted, timeout=2.0), "HALT broadcast not obeyed"
    with pytest.raises(ArmHalted):
        cube.move_pos(1, 0.0)


def test_single_dropped_reply_is_retried(cube: PowerCube, sim: SimulatedArm,
                                         caplog: pytest.LogCaptureFixture) -> None:
    cyc = CyclicStep(cube, JOINTS)
    stream(cyc, 3)
    sim.drop_replies(3, 1)
    with caplog.at_level(logging.WARNING):
        stream(cyc, 3)
    assert cube.stats.retries == 1 and cube.halted is None
    assert "module 3: no reply to MOVE FSTEP_EXT (0x10)" in caplog.text
    assert sim.replies_dropped == 1


def test_dropped_replies_beyond_the_retry(cube: PowerCube, sim: SimulatedArm) -> None:
    cyc = CyclicStep(cube, JOINTS)
    stream(cyc, 3)
    sim.drop_replies(3, 2)
    with pytest.raises(ReplyTimeout, match="module 3 did not answer MOVE FSTEP_EXT") as info:
        stream(cyc, 3)
    assert info.value.module == 3
    assert_halted(cube, sim)


def test_module_stops_answering(cube: PowerCube, sim: SimulatedArm) -> None:
    cyc = CyclicStep(cube, JOINTS)
    stream(cyc, 3)
    sim.silence(4)
    with pytest.raises(ReplyTimeout, match="module 4"):
        stream(cyc, 3)
    assert_halted(cube, sim)  # the silent module still obeyed the HALT broadcast
    sim.silence(4, False)
    cube.recover()
    stream(cyc, 3)


def test_one_late_reply_is_paired_correctly(cube: PowerCube, sim: SimulatedArm) -> None:
    cyc = CyclicStep(cube, JOINTS)
    stream(cyc, 3)
    sim.delay_replies(2, 1.4 * cube.options.timeout, count=1)
    stream(cyc, 3)
    assert cube.stats.late == 1 and cube.stats.retries == 1
    assert cube.halted is None
    cube.state(2)  # the queue holds nothing stale: no LateReply


def test_persistently_late_replies(cube: PowerCube, sim: SimulatedArm) -> None:
    cyc = CyclicStep(cube, JOINTS)
    stream(cyc, 3)
    sim.delay_replies(2, 1.4 * cube.options.timeout)
    # the marker request's reply is late as well: the resynchronisation times out
    with pytest.raises(ReplyTimeout, match=r"module 2 did not answer MOVE FSTEP_EXT.*nor the "
                       "resynchronising GET"):
        stream(cyc, 5)
    assert_halted(cube, sim)


def test_repeated_late_replies_within_the_retry_window(cube: PowerCube, sim: SimulatedArm
                                                       ) -> None:
    cyc = CyclicStep(cube, JOINTS)
    stream(cyc, 3)
    sim.delay_replies(2, 1.4 * cube.options.timeout, count=1)
    stream(cyc, 2)
    assert cube.stats.late == 1
    sim.delay_replies(2, 1.4 * cube.options.timeout, count=1)
    with pytest.raises(LateReply, match=r"module 2 needed a second retry.*persistently late"):
        stream(cyc, 2)
    assert_halted(cube, sim)


def test_very_late_replies_time_out(cube: PowerCube, sim: SimulatedArm) -> None:
    sim.delay_replies(5, 3 * cube.options.timeout)
    with pytest.raises(ReplyTimeout, match="module 5 did not answer GET ACT_STATE"):
        cube.state(5)
    assert_halted(cube, sim)


def test_module_enters_error_state(cube: PowerCube, sim: SimulatedArm) -> None:
    cyc = CyclicStep(cube, JOINTS)
    stream(cyc, 3)
    sim.inject_error(3, int(S.TOW_ERROR))
    text = re.escape("module 3 reports ERROR|HOME|HALT|TOW_ERROR: following error")
    with pytest.raises(ModuleFault, match=text) as info:
        stream(cyc, 3)
    assert not isinstance(info.value, NeedsPowerCycle)
    assert info.value.state & S.TOW_ERROR
    assert_halted(cube, sim)
    cube.recover()  # errors latch until reset; recovery is explicit
    assert cube.halted is None
    stream(cyc, 3)


def test_power_fault_needs_a_power_cycle(cube: PowerCube, sim: SimulatedArm) -> None:
    cyc = CyclicStep(cube, JOINTS)
    stream(cyc, 2)
    sim.inject_error(1, int(S.POW_FET_TEMP))
    with pytest.raises(NeedsPowerCycle, match=r"POW_FET_TEMP.*switch the arm off and on"):
        stream(cyc, 2)
    assert_halted(cube, sim)
    with pytest.raises(NeedsPowerCycle):
        cube.recover()
    sim.power_cycle()
    cube.recover()
    stream(cyc, 2)


def test_bus_error_frame(cube: PowerCube, sim: SimulatedArm) -> None:
    cyc = CyclicStep(cube, JOINTS)
    stream(cyc, 2)
    sim.bus_error()
    sim.wait_for(lambda s: s.node.error_frames >= 1)
    with pytest.raises(BusError, match="CAN error frame"):
        stream(cyc, 2)
    assert_halted(cube, sim)


def test_send_failure_on_a_closed_bus(cube: PowerCube, sim: SimulatedArm) -> None:
    cyc = CyclicStep(cube, JOINTS)
    stream(cyc, 5)
    cube.bus.shutdown()
    with pytest.raises(BusError, match="failed"):
        stream(cyc, 1)
    assert cube.halted is not None
    # the HALT could not be sent either: the step horizon stops the arm by itself
    assert sim.wait_for(lambda s: all(not s.snapshot(j).state & S.MOTION for j in JOINTS),
                        timeout=2.0)


def test_unexpected_frame_is_an_error(cube: PowerCube, sim: SimulatedArm) -> None:
    import can

    other = can.Bus(interface="virtual", channel=sim.bus.channel_info.split()[-1])
    try:
        other.send(can.Message(arbitration_id=0x0A2, data=bytes.fromhex("0A 3C 00 00 00 00"),
                               is_extended_id=False))
        with pytest.raises(LateReply, match="module 2 sent an unexpected frame 0a 3c"):
            cube.state(1)
        assert_halted(cube, sim)
    finally:
        other.shutdown()


def test_retries_can_be_disabled(sim: SimulatedArm, channel: str) -> None:
    from hardware.powercube.driver import DriverOptions

    cube = PowerCube.open(f"VIRTUAL:{channel},1000", [1], options=DriverOptions(
        timeout=0.25, retries=0))
    try:
        sim.drop_replies(1, 1)
        with pytest.raises(ReplyTimeout, match="retries disabled"):
            cube.state(1)
        assert_halted_one = sim.wait_for(lambda s: bool(s.snapshot(1).state & S.HALT))
        assert assert_halted_one
    finally:
        cube.close()
