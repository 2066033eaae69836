"""The bus monitor in its own process: it halts modules of another process on the bus, the
loop learns of it from the bus and from the report, and a killed loop leaves an arm that
stands still (the monitor says so)."""

from __future__ import annotations

import os
import re
import select
import signal
import subprocess
import sys
import time

import can
import numpy as np
import pytest

from hardware.loopcan import LoopCanBus
from hardware.powercube import PowerCubeArm
from hardware.powercube import protocol as p
from hardware.powercube.arm import ArmConfig
from hardware.powercube.errors import HaltedByBus
from hardware.powercube.sim import thesis_arm_specs
from hardware.powercube.sim.process import start_arm_process
from modelctl.monitor.process import MonitorConfig, MonitorProcess
from modelctl.resources import ARM_URDF, shipped_urdf

IDS = (1, 2, 3, 4, 5)


def _get(bus: can.BusABC, module: int, param: int, timeout: float = 0.5) -> float:
    arb, data = p.encode_get_param(module, param)
    bus.send(can.Message(arbitration_id=arb, data=data, is_extended_id=False))
    end = time.monotonic() + timeout
    while time.monotonic() < end:
        m = bus.recv(max(0.0, end - time.monotonic()))
        if m is not None and m.arbitration_id == p.ID_ACK + module and bytes(m.data[:2]) == \
                bytes((p.Cmd.GET_PARAM, param)):
            return float(p.decode_get_reply(param, m.data))
    raise AssertionError(f"module {module} did not answer GET 0x{param:02X}")


@pytest.fixture
def arm_process():
    ap = start_arm_process(thesis_arm_specs())
    yield ap
    ap.close()


def test_monitor_halt_on_the_bus_reaches_modules_in_another_process(arm_process) -> None:
    monitor = MonitorProcess(MonitorConfig(urdf=str(shipped_urdf(ARM_URDF)),
                                           bus=arm_process.bus_config(), joint_ids=IDS,
                                           table_height=0.0))
    arm = PowerCubeArm(ArmConfig(init=arm_process.bus_config()))
    try:
        arm.start()
        q = np.array(arm.read().q)
        # drive joint 2 (pitch down) toward the table at the velocity limit, as a faulty
        # host would if nothing else checked it: the monitor must stop it
        with pytest.raises(HaltedByBus, match="broadcast HALT"):
            for _ in range(2000):
                q[1] = min(q[1] + 0.004, 1.9)
                q[2] = min(q[2] + 0.004, 1.9)
                arm.send(q, 0.01)
                time.sleep(0.01)
        deadline = time.monotonic() + 2.0
        while not monitor.unsafe_commands and time.monotonic() < deadline:
            monitor.poll()
            time.sleep(0.01)
        assert monitor.unsafe_commands >= 1
        assert monitor.violations[0].reason
        # the modules, in the arm's process, hold HALT: ask them over a third handle
        tap = LoopCanBus(arm_process.channel)
        try:
            for j in IDS:
                assert int(_get(tap, j, p.Param.ACT_STATE)) & p.State.HALT
        finally:
            tap.shutdown()
    finally:
        arm.close()
        monitor.finish()


def _read_until(proc: subprocess.Popen, pattern: str, timeout: float) -> re.Match[str]:
    assert proc.stderr is not None
    end = time.monotonic() + timeout
    seen = []
    while time.monotonic() < end:
        ready, _, _ = select.select((proc.stderr,), (), (), 0.2)
        if not ready:
            continue
        line = proc.stderr.readline()
        if not line:
            break
        seen.append(line)
        m = re.search(pattern, line)
        if m:
            return m
    raise AssertionError(f"no line matching {pattern!r} within {timeout} s; saw: {seen[-5:]}")


def test_a_killed_loop_leaves_the_arm_standing_and_the_monitor_says_so() -> None:
    """SIGKILL of the control loop's process mid-motion: the step commands end within one
    step horizon, the monitor (its own process) halts, checks and reports."""
    proc = subprocess.Popen(
        [sys.executable, "-m", "modelctl", "teleop", "--realtime", "--no-log",
         "--no-scene", "--duration", "60"],
        stdout=subprocess.DEVNULL, stderr=subprocess.PIPE, text=True, bufsize=1)
    tap = None
    try:
        m = _read_until(proc, r"loopcan channel '([^']+)'", 120)
        tap = LoopCanBus(m.group(1))
        # wait until the arm is commanded to move (the scripted operator engages after
        # its familiarisation), then kill the loop mid-motion
        last: dict[int, float] = {}
        moving_since = None
        end = time.monotonic() + 60
        while time.monotonic() < end:
            msg = tap.recv(0.1)
            if msg is None or msg.arbitration_id - p.ID_PUT not in IDS:
                continue
            d = msg.data
            if len(d) == 8 and d[0] == p.Cmd.SET_MOVE:
                j = msg.arbitration_id - p.ID_PUT
                x = float(np.frombuffer(bytes(d[2:6]), "<f4")[0])
                if j in last and abs(x - last[j]) > 1e-4:
                    moving_since = moving_since or time.monotonic()
                last[j] = x
            if moving_since is not None and time.monotonic() - moving_since > 0.5:
                break
        assert moving_since is not None, "the arm never moved"
        os.kill(proc.pid, signal.SIGKILL)
        t_kill = time.monotonic()
        line = _read_until(proc, r"modelctl monitor: .*", 30)
        assert "process ended without stopping the session" in line.group(0)
        assert "stands still" in line.group(0)
        # independently of the monitor: the modules report no velocity, and no motion
        while tap.recv(0.0) is not None:
            pass
        time.sleep(max(0.0, t_kill + 0.05 - time.monotonic()))
        first = [_get(tap, j, p.Param.ACT_FPOS) for j in IDS]
        speeds = [_get(tap, j, p.Param.ACT_FVEL) for j in IDS]
        time.sleep(0.05)
        second = [_get(tap, j, p.Param.ACT_FPOS) for j in IDS]
        assert speeds == [0.0] * len(IDS)
        assert first == second
    finally:
        if tap is not None:
            tap.shutdown()
        if proc.poll() is None:
            proc.kill()
        proc.wait(10)
