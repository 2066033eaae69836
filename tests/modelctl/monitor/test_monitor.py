"""BusMonitor on a python-can virtual bus: hand-sent frames and the simulated arm."""

from __future__ import annotations

import itertools
import os
import struct
import threading
import time
from collections.abc import Iterator

import can
import numpy as np
import pytest

from hardware.powercube import protocol as p
from hardware.powercube.errors import ArmHalted, HaltedByBus
from hardware.powercube.sim import SimulatedArmSession, start_simulated_arm
from modelctl.model import RobotModel
from modelctl.monitor import BusMonitor, MonitorBusError
from modelctl.monitor.judge import Judge
from modelctl.scene.obstacle import Box

IDS = (1, 2, 3, 4, 5)
SAFE = np.array([0.0, -0.5, 0.5, 0.5, 0.0])
_names = itertools.count()


@pytest.fixture
def channel() -> str:
    return f"monitor-test-{os.getpid()}-{next(_names)}"


@pytest.fixture
def sender(channel: str) -> Iterator[can.BusABC]:
    bus = can.Bus(interface="virtual", channel=channel)
    yield bus
    bus.shutdown()


@pytest.fixture
def listener(channel: str) -> Iterator[can.BusABC]:
    bus = can.Bus(interface="virtual", channel=channel)
    yield bus
    bus.shutdown()


def _send(bus: can.BusABC, frame: tuple[int, bytes]) -> None:
    bus.send(can.Message(arbitration_id=frame[0], data=frame[1], is_extended_id=False))


def _cycle(bus: can.BusABC, q: np.ndarray, t: float = 0.02) -> None:
    for j, v in zip(IDS, q, strict=True):
        _send(bus, p.encode_move_step(j, float(v), t, extended=True))
    _send(bus, p.encode_start_motion_all())


def _halts(bus: can.BusABC) -> int:
    n = 0
    while (msg := bus.recv(0.0)) is not None:
        n += msg.arbitration_id == p.ID_ALL and bytes(msg.data) == b"\x02\x00"
    return n


class _Offset:
    """A joint map module = q - offset."""

    def __init__(self, offset: np.ndarray) -> None:
        self.offset = offset

    def to_model(self, module_positions: np.ndarray) -> np.ndarray:
        return module_positions + self.offset


def test_hand_sent_commands(arm: RobotModel, sender: can.BusABC, listener: can.BusABC) -> None:
    mon = BusMonitor(listener, arm, joint_ids=IDS, table_height=0.0)
    _cycle(sender, SAFE)
    _cycle(sender, SAFE + 0.004)
    assert mon.poll() == 12
    # unknown sync state: judged at every frame once every joint is known
    assert mon.commands_judged == 6 and mon.incomplete == 4 and mon.unsafe_commands == 0
    assert mon.min_table_clearance == pytest.approx(
        Judge(arm, table_height=0.0).judge((SAFE + 0.004).astype(np.float32)).table_clearance,
        abs=1e-9)
    assert _halts(sender) == 0
    # a jump of 0.1 rad in 20 ms (5 rad/s) on joint 1
    _send(sender, p.encode_move_step(1, float(SAFE[0] + 0.1), 0.02, extended=True))
    mon.poll()
    assert mon.unsafe_commands == 1 and "joint1 commanded at" in mon.violations[0].reason
    assert _halts(sender) == 1 and mon.halts_sent == 1
    # the modules are halted now: their motion frames are not commands until a reset
    _cycle(sender, SAFE)
    mon.poll()
    assert mon.decoder.ignored_while_halted == 5 and mon.unsafe_commands == 1


def test_sync_motion_with_a_joint_map(arm: RobotModel, sender: can.BusABC,
                                      listener: can.BusABC) -> None:
    offset = np.array([0.0, 0.2, -0.1, 0.0, 0.3])
    mon = BusMonitor(listener, arm, joint_ids=IDS, table_height=0.0,
                     joint_map=_Offset(offset))
    for j in IDS:
        _send(sender, p.encode_set_param(j, p.Param.ACT_CONFIG, int(p.Config.SYNC_MOTION)))
    _cycle(sender, SAFE - offset)
    mon.poll()
    assert mon.commands_judged == 1 and mon.unsafe_commands == 0  # once per cycle
    _cycle(sender, INTO := np.array([0.0, 1.0, 0.8, 0.5, 0.0]) - offset)
    mon.poll()
    assert mon.unsafe_commands == 1
    v = mon.violations[0]
    assert "~ table: penetrates" in v.reason
    np.testing.assert_allclose(v.configuration, INTO + offset, atol=1e-6)


def test_velocity_mode_and_unjudgeable_motion(arm: RobotModel, sender: can.BusABC,
                                              listener: can.BusABC) -> None:
    mon = BusMonitor(listener, arm, joint_ids=IDS, table_height=0.0, halt_on_violation=False,
                     velocity_horizon=0.05)
    _cycle(sender, SAFE)
    mon.poll()
    _send(sender, (p.ID_ACK + 3, bytes((0x0B, 0x10)) + struct.pack("<fBB", 0.5, 0, 0)))
    _send(sender, p.encode_move_vel(3, 0.3, extended=True))  # 0.3 rad/s: within the limit
    mon.poll()
    assert mon.unsafe_commands == 0
    assert mon.judge.result.table_clearance > 0
    _send(sender, p.encode_move_vel(3, 0.6, extended=True))
    mon.poll()
    assert mon.unsafe_commands == 1 and "joint3 commanded at 0.600/s" in mon.violations[-1].reason
    _send(sender, (p.ID_PUT + 2, bytes((0x0B, p.Motion.FCUR)) + struct.pack("<f", 2.0)))
    mon.poll()
    assert mon.unsafe_commands == 2 and "cannot be judged" in mon.violations[-1].reason
    assert mon.halts_sent == 0 and _halts(sender) == 0


@pytest.fixture
def session() -> Iterator[SimulatedArmSession]:
    s = start_simulated_arm(start=False)
    yield s
    s.close()


def _monitor_on(session: SimulatedArmSession, arm: RobotModel) -> tuple[BusMonitor, can.BusABC]:
    bus = can.Bus(interface="virtual", channel=session.channel)
    return BusMonitor(bus, arm, joint_ids=IDS, table_height=0.0), bus


def test_simulated_arm_safe_stream(arm: RobotModel, session: SimulatedArmSession) -> None:
    mon, bus = _monitor_on(session, arm)
    try:
        session.arm.start()
        mon.poll()
        # learned from the driver's 0x39 writes: SYNC_MOTION cleared at start (issue 14)
        assert mon.decoder.sync == [False] * 5
        q0 = session.arm.read().q
        for k in range(40):
            session.arm.send(q0 + np.array([0.03 * np.sin(0.1 * k), -0.002 * k, 0, 0, 0]),
                             0.01)
            mon.poll()
        # without SYNC_MOTION every step frame starts its module at once: one judgement each
        assert mon.commands_judged == 40 * 5
        assert mon.unsafe_commands == 0 and mon.halts_sent == 0
        assert 0.1 < mon.min_table_clearance < 0.3 and mon.min_self_distance > 0
    finally:
        bus.shutdown()


def test_simulated_arm_dive_into_the_table_is_halted(arm: RobotModel,
                                                     session: SimulatedArmSession) -> None:
    mon, bus = _monitor_on(session, arm)
    try:
        session.arm.start()
        q = session.arm.read().q
        drive = np.array([0.0, 0.004, 0.004, 0.004, 0.0])  # 0.4 rad/s: within the limits
        for _ in range(200):
            q = q + drive
            session.arm.send(q, 0.01)  # straight through the driver: no guard
            mon.poll()
            if mon.unsafe_commands:
                break
        assert mon.unsafe_commands == 1 and mon.halts_sent == 1
        v = mon.violations[0]
        assert "~ table: penetrates" in v.reason
        # judged frame by frame (no SYNC_MOTION): the first joint whose new target makes
        # the configuration unsafe decides, the others may still hold the previous one
        assert np.all(np.abs(np.array(v.configuration) - q) <= drive + 1e-6)
        assert Judge(arm, table_height=0.0).judge(q - drive).safe  # the cycle before was safe
        assert session.sim.wait_for(lambda s: s.all_halted())
        drv = session.arm.driver
        assert drv is not None
        # the driver learns of the monitor's HALT from the bus: it latches and refuses
        # motion until recover()
        with pytest.raises(HaltedByBus):
            drv.states(list(IDS))
        with pytest.raises(ArmHalted):
            session.arm.send(q + drive, 0.01)
        mon.poll()
        assert mon.unsafe_commands == 1
    finally:
        bus.shutdown()


def test_background_thread(arm: RobotModel, session: SimulatedArmSession) -> None:
    mon, bus = _monitor_on(session, arm)
    try:
        mon.start()
        session.arm.start()
        q0 = session.arm.read().q
        for k in range(20):
            session.arm.send(q0 + np.array([0.002 * k, 0, 0, 0, 0]), 0.01)
        deadline = time.monotonic() + 5.0
        while mon.decoder.starts < 20 and time.monotonic() < deadline:
            time.sleep(0.01)
        mon.stop()
        assert mon.error is None
        assert mon.commands_judged == 20 * 5 and mon.unsafe_commands == 0
    finally:
        mon.stop()
        bus.shutdown()


def test_joint_count_must_match(arm: RobotModel, listener: can.BusABC) -> None:
    with pytest.raises(ValueError, match="joint module ids"):
        BusMonitor(listener, arm, joint_ids=(1, 2, 3), table_height=0.0)


def test_the_motion_between_commands_is_judged(arm: RobotModel, channel: str,
                                               sender: can.BusABC, listener: can.BusABC) -> None:
    pose = np.eye(4)
    pose[:3, 3] = (0.6, 0.0, 0.268)
    station = Box("station", pose, np.array([0.1, 0.1, 0.1]))
    other = can.Bus(interface="virtual", channel=channel)
    try:
        swept = BusMonitor(listener, arm, joint_ids=IDS, table_height=0.0, obstacles=[station])
        targets_only = BusMonitor(other, arm, joint_ids=IDS, table_height=0.0,
                                  obstacles=[station], sweep=False)
        qa, qb = np.array([-0.8, 0, 0, 0, 0.0]), np.array([0.8, 0, 0, 0, 0.0])
        _cycle(sender, qa)
        _cycle(sender, qa + 0.002)  # a small step: certified without an exact check
        for mon in (swept, targets_only):
            mon.poll()
            assert mon.unsafe_commands == 0 and mon.sweep_evaluations == 0
        _cycle(sender, qb, t=4.0)  # 1.6 rad in 4 s: within the velocity limit
        swept.poll()
        targets_only.poll()
        assert targets_only.unsafe_commands == 0  # both targets are free
        assert swept.unsafe_commands == 1 and swept.sweep_evaluations > 0
        assert "passes through contact" in swept.violations[0].reason
        assert "obstacle 'station'" in swept.violations[0].reason
    finally:
        other.shutdown()


def test_a_failing_bus_ends_the_run_with_one_line(arm: RobotModel, channel: str) -> None:
    bus = can.Bus(interface="virtual", channel=channel)
    mon = BusMonitor(bus, arm, joint_ids=IDS, table_height=0.0)
    bus.shutdown()
    with pytest.raises(MonitorBusError, match="receiving failed"):
        mon.run(threading.Event())
    assert mon.halt_failures == 1 and mon.halts_sent == 0  # the HALT could not go out either


def test_velocity_mode_is_watched_without_new_frames(arm: RobotModel, sender: can.BusABC,
                                                     listener: can.BusABC) -> None:
    mon = BusMonitor(listener, arm, joint_ids=IDS, table_height=0.0, velocity_horizon=0.05)
    _cycle(sender, SAFE)
    mon.poll()
    _send(sender, p.encode_move_vel(2, 0.4, extended=True))  # joint 2 pitches down at 0.4/s
    _send(sender, (p.ID_ACK + 2, bytes((0x0B, 0x11)) + struct.pack("<fBB", SAFE[1], 0x10, 0)))
    mon.poll()
    msg_time = mon.decoder.command_time[1]
    ack_time = mon.decoder.measured_time[1]  # the estimate runs from the later of the two
    assert ack_time >= msg_time and mon.unsafe_commands == 0
    judge = Judge(arm, table_height=0.0)
    # the host falls silent: the monitor keeps judging where the module has got to
    t = msg_time
    while mon.unsafe_commands == 0 and t < msg_time + 10.0:
        t += 0.02
        mon.poll(now=t)
    assert mon.unsafe_commands == 1 and mon.halts_sent == 1
    v = mon.violations[0]
    q = SAFE.copy()
    q[1] += 0.4 * (t - ack_time + 0.05)
    np.testing.assert_allclose(v.configuration, q, atol=1e-6)
    assert not judge.judge(q).safe
    q[1] -= 0.4 * 0.04  # judged every half horizon: the previous check was at most 40 ms ago
    assert judge.judge(q).safe
