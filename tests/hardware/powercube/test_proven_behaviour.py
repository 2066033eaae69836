"""Issue 14: the driver behaves like the drivers that ran on real modules (IPA, KTH,
libm5api), on the simulated arm. None of these tests rests on a simulator invention alone
(see the ASSUMPTION list in hardware/powercube/sim/module.py)."""

from __future__ import annotations

import dataclasses
import logging
import struct
import time

import numpy as np
import pytest

from hardware.powercube import protocol as p
from hardware.powercube.arm import ArmConfig
from hardware.powercube.cyclic import CyclicStep
from hardware.powercube.driver import DriverOptions, PowerCube
from hardware.powercube.errors import ArmHalted, CommandError, ModuleFault, UnexpectedReply
from hardware.powercube.sim import SimulatedArm, start_simulated_arm, thesis_arm_specs

from .conftest import TEST_OPTIONS

S = p.State
JOINTS = [1, 2, 3, 4, 5]


# -- 1. sync motion and stale moves --------------------------------------------------------

def test_default_arm_has_no_sync_motion_and_moves_start_at_once() -> None:
    config = ArmConfig(options=TEST_OPTIONS)
    with start_simulated_arm(config=config) as s:
        drv = s.arm.driver
        assert drv is not None
        drv.move_pos(1, 0.05)
        assert drv.queued_moves == frozenset()
        drv.wait_motion_end([1], timeout=10.0)  # waits for a move that really ran
        assert s.sim.snapshot(1).position == pytest.approx(0.05, abs=1e-6)


def test_stale_queued_move_cannot_be_started_by_the_cyclic_broadcast() -> None:
    """SYNC_MOTION on (the caller asked): a single-module move queued without a start is
    neither reported done nor started by the cyclic command's 0F; both are refused with the
    reason and the arm halts, and module 1 never moved."""
    config = ArmConfig(options=TEST_OPTIONS, sync_motion=True)
    with start_simulated_arm(config=config) as s:
        arm, sim = s.arm, s.sim
        drv = arm.driver
        assert drv is not None
        drv.move_pos(1, 0.3)
        assert drv.queued_moves == {1}
        with pytest.raises(CommandError, match=r"modules \[1\] hold a move queued"):
            drv.wait_motion_end([1], timeout=1.0)
        drv.recover()
        drv.move_pos(1, 0.3)
        with pytest.raises(CommandError, match=r"modules \[1\] hold a queued move .* cyclic"):
            arm.send(np.zeros(5), 0.01)
        assert sim.wait_for(lambda x: x.all_halted())
        assert not [d for a, d in list(sim.received) if a == 0x100 and d[:1] == b"\x0f"]
        assert sim.snapshot(1).position == 0.0


def test_gripper_start_does_not_start_a_queued_joint_move() -> None:
    config = ArmConfig(options=TEST_OPTIONS, sync_motion=True)
    with start_simulated_arm(config=config) as s:
        drv = s.arm.driver
        assert drv is not None
        drv.move_pos(2, 0.2)
        with pytest.raises(CommandError, match=r"modules \[2\] .* the gripper move"):
            s.arm.gripper.move(0.03)
        assert s.sim.snapshot(2).position == 0.0


def test_explicit_start_runs_queued_moves_then_wait_sees_them(cube: PowerCube,
                                                              sim: SimulatedArm) -> None:
    cube.set_sync_motion(1, True)
    cube.move_pos(1, 0.05)
    assert sim.snapshot(1).position == 0.0
    cube.start_motion_all()
    cube.wait_motion_end([1], timeout=10.0)
    assert cube.position(1) == pytest.approx(0.05, abs=1e-6)


# -- 2. the cyclic step's horizon ----------------------------------------------------------

def test_cyclic_target_is_exactly_the_commanded_configuration(cube: PowerCube,
                                                              sim: SimulatedArm) -> None:
    """The horizon stretches the step time only: the wire carries q itself."""
    cyc = CyclicStep(cube, JOINTS, horizon=0.01)
    cyc.prime()
    q = np.array([0.004, -0.003, 0.002, 0.001, -0.004])
    cyc.send(q, 0.01)
    for j, v in zip(JOINTS, q, strict=True):
        d = [d for a, d in list(sim.received) if a == 0x0E0 + j][-1]
        assert struct.unpack_from("<fH", d, 2) == (pytest.approx(v, abs=1e-7), 20)


# -- 3. recovery timing --------------------------------------------------------------------

class _RecordingClock:
    """A clock that records every sleep and what the simulator received before it."""

    def __init__(self, sim: SimulatedArm) -> None:
        self.sim = sim
        self.t = 0.0
        self.sleeps: list[tuple[float, list[bytes]]] = []

    def now(self) -> float:
        return self.t

    def sleep(self, s: float) -> None:
        time.sleep(0.05)  # real time for the simulator thread to take what was sent
        self.sleeps.append((s, [d for _, d in list(self.sim.received)]))
        self.t += s


def test_recovery_timing(sim: SimulatedArm, channel: str) -> None:
    """IPA ``Recover``: HALT, 0.5 s, RESET, 0.5 s ("time for reboot"), then the states; the
    waits go through the injected clock."""
    clock = _RecordingClock(sim)
    opts = dataclasses.replace(TEST_OPTIONS, halt_wait=0.5, reset_wait=0.5)
    cube = PowerCube.open(f"VIRTUAL:{channel},1000", [1, 2], options=opts, clock=clock)
    try:
        cube.halt_all("test")
        assert sim.wait_for(lambda x: x.all_halted())
        n0 = len(sim.received)
        cube.recover()
        assert [s for s, _ in clock.sleeps] == [0.5, 0.5]
        before_first, before_second = (frames[n0:] for _, frames in clock.sleeps)
        assert before_first == [bytes.fromhex("02 00")]  # HALT broadcast, nothing else
        assert before_second[1:] == [b"\x00", b"\x00"]  # then RESET each, acknowledged
        after = [d for _, d in list(sim.received)][n0 + len(before_second):]
        assert after[:1] == [bytes.fromhex("0A 27")]  # states read after the second wait
        assert cube.halted is None
    finally:
        cube.close()


# -- 4. ACK checks -------------------------------------------------------------------------

def test_ack_without_success_byte_is_accepted_and_logged(cube: PowerCube, sim: SimulatedArm,
                                                         caplog: pytest.LogCaptureFixture
                                                         ) -> None:
    sim.rewrite_replies(1, b"\x08\x4f", b"\x08\x4f")  # a firmware answering with DLC 2
    with caplog.at_level(logging.WARNING):
        cube.set_ramp_vel(1, 0.2)
    assert cube.halted is None and cube.stats.lenient_acks == 1
    assert "acknowledged SET ACT_FRAMPVEL (0x4F) with 08 4f" in caplog.text


def test_strict_acks_option_refuses_it(sim: SimulatedArm, channel: str) -> None:
    opts = dataclasses.replace(TEST_OPTIONS, strict_acks=True)
    cube = PowerCube.open(f"VIRTUAL:{channel},1000", JOINTS, options=opts)
    try:
        sim.rewrite_replies(1, b"\x0b\x04", b"\x0b\x04\x00")
        with pytest.raises(UnexpectedReply, match="lacks the 0x64"):
            cube.move_pos(1, 0.01)
        assert cube.halted is not None
        with pytest.raises(ArmHalted):
            cube.move_pos(1, 0.0)
    finally:
        cube.close()


def test_ack_that_does_not_echo_is_still_refused(cube: PowerCube, sim: SimulatedArm) -> None:
    """Bytes 0-1 are always checked (libm5api): a SET ACK echoing another parameter is not
    a reply to this request."""
    sim.rewrite_replies(1, b"\x08\x4f", b"\x08\x50\x64")
    with pytest.raises(Exception):  # noqa: B017 - late/unexpected/timeout are all refusals
        cube.set_ramp_vel(1, 0.2)
    assert cube.halted is not None


# -- 5. watchdog ---------------------------------------------------------------------------

def test_module_with_watchdog_enabled_is_refused_at_start() -> None:
    specs = thesis_arm_specs()
    specs[2] = dataclasses.replace(specs[2], act_config=int(p.Config.WATCHDOG_ENABLE))
    with pytest.raises(ModuleFault, match=r"module 3 has WATCHDOG_ENABLE set .* vendor tool"):
        start_simulated_arm(config=ArmConfig(options=TEST_OPTIONS), specs=specs)


def test_driver_options_validate_waits() -> None:
    with pytest.raises(CommandError, match="reset_wait"):
        DriverOptions(reset_wait=-1.0)


# -- 7. the 0x62 gate ----------------------------------------------------------------------

@pytest.mark.parametrize(("version", "uses_0x62"), [(0x4638, True), (0x3518, False),
                                                    (0x3200, False), (0x2600, True)])
def test_arm_reads_through_0x62_only_under_the_ipa_gate(version: int, uses_0x62: bool) -> None:
    specs = [dataclasses.replace(s, version=version) for s in thesis_arm_specs()]
    with start_simulated_arm(config=ArmConfig(options=TEST_OPTIONS), specs=specs) as s:
        n0 = len(s.sim.received)
        state = s.arm.read()
        asked = [d[:2] for a, d in list(s.sim.received)[n0:] if a == 0x0C1]
        assert asked == ([bytes.fromhex("0A 62")] if uses_0x62 else
                         [bytes.fromhex("0A 3C"), bytes.fromhex("0A 27")])
        assert state.q.shape == (5,)
