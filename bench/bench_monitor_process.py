"""The bus monitor in its own process on a saturated 1 Mbit/s bus: what share of a core it
needs, hence how many saturated buses it could keep up with.

A bare loopcan wire in its own process (``python -m hardware.loopcan``, 1 Mbit/s:
every frame takes its exact bit time) carries the driver's cycle mix (5 extended step
commands, their 5 extended ACKs, the start broadcast) from a feeder that keeps it busy;
the monitor (``python -m modelctl.monitor.process``: its own interpreter, model, collision
geometry and bus handle) judges every configuration (one per step frame: without
SYNC_MOTION each module moves at its own frame) and the motion between them. Measured: the
monitor process's CPU time over the run (``/proc``), the configurations it judged, and
what is lost (none may be). Its capacity in saturated buses is the run's wall time over
its CPU time: a monitor busy 8 % of the time could follow 12 such buses. Target (issue
18): ≥ 10× a saturated 1 Mbit/s bus in configurations judged per second.
Run: ``python -m bench monitor_process``.
"""

from __future__ import annotations

import os
import subprocess
import sys
import time
from pathlib import Path

import can
import numpy as np

from bench.reference import ratio, reference_us
from hardware.loopcan import LoopCanBus
from hardware.powercube import budget
from hardware.powercube import protocol as p
from modelctl.monitor.process import MonitorConfig, MonitorProcess
from modelctl.resources import ARM_URDF, shipped_urdf

IDS = (1, 2, 3, 4, 5)
SECONDS = 10.0


def _cycle(q: np.ndarray) -> list[can.Message]:
    out = []
    for j, v in zip(IDS, q, strict=True):
        arb, data = p.encode_move_step(j, float(v), 0.02, extended=True)
        out.append(can.Message(arbitration_id=arb, data=data, is_extended_id=False))
    for j, v in zip(IDS, q, strict=True):
        data = bytes((0x0B, 0x10)) + np.float32(v).tobytes() + b"\x20\x00"
        out.append(can.Message(arbitration_id=p.ID_ACK + j, data=data, is_extended_id=False))
    arb, data = p.encode_start_motion_all()
    out.append(can.Message(arbitration_id=arb, data=data, is_extended_id=False))
    return out


def _cpu_s(pid: int) -> float:
    fields = Path(f"/proc/{pid}/stat").read_text().rsplit(")", 1)[1].split()
    return (int(fields[11]) + int(fields[12])) / os.sysconf("SC_CLK_TCK")


def main() -> None:
    ref = reference_us()
    print(f"reference (Pinocchio FK + frame Jacobian): {ref:.2f} µs")
    w = budget.frame_bits_worst
    bus_cycles = 1_000_000 / (5 * w(8) + 5 * w(8) + w(2))
    print(f"saturated 1 Mbit/s bus (worst-case stuffing): {bus_cycles:.0f} cycles/s, "
          f"{5 * bus_cycles:.0f} configurations to judge per second")
    channel = f"bench-monitor-{os.getpid()}"
    wire = subprocess.Popen([sys.executable, "-m", "hardware.loopcan", channel],
                            stdout=subprocess.PIPE, text=True)
    assert wire.stdout is not None
    wire.stdout.readline()
    monitor = MonitorProcess(MonitorConfig(urdf=str(shipped_urdf(ARM_URDF)),
                                           bus={"interface": "loopcan", "channel": channel},
                                           joint_ids=IDS, table_height=0.0,
                                           silence_timeout=60.0))
    feeder = LoopCanBus(channel)
    try:
        rng = np.random.default_rng(0)
        q = np.array([0.0, -0.5, 0.5, 0.5, 0.0])
        cycles = 0
        cpu0 = _cpu_s(monitor.pid)
        t0 = time.perf_counter()
        while time.perf_counter() - t0 < SECONDS:
            q += rng.uniform(-0.002, 0.002, size=5)   # ≤ 0.1 rad/s at 20 ms steps: safe
            for m in _cycle(q):
                feeder.send(m)     # blocks once the wire's queue is full: a saturated bus
            cycles += 1
            if cycles % 50 == 0:
                monitor.poll()
        feed_s = time.perf_counter() - t0
        time.sleep(0.3)                                 # the last frames arrive
        cpu = _cpu_s(monitor.pid) - cpu0
        summary = monitor.finish() or {}
    finally:
        feeder.shutdown()
        wire.terminate()
        wire.wait()
    judged = int(summary.get("commands_judged", 0))
    exact = summary.get("exact_evaluations")
    print(f"fed {cycles} cycles in {feed_s:.1f} s ({cycles / feed_s:.0f} cycles/s = "
          f"{cycles / feed_s / bus_cycles:.2f}× the worst-case saturated bus; exact frame "
          "lengths are shorter)")
    print(f"judged {judged} configurations of {5 * cycles} commanded"
          + (f" ({exact} evaluated exactly, the others certified by the motion bound)"
             if exact is not None else "") + f"; unsafe {summary.get('unsafe_commands')}")
    per = cpu / max(judged, 1) * 1e6
    print(f"monitor CPU {cpu:.2f} s in {feed_s:.1f} s ({100 * cpu / feed_s:.1f} % of a core): "
          f"{per:.1f} µs per configuration ({ratio(per, ref)}), capacity "
          f"{judged / max(cpu, 1e-9):.0f} configurations/s = "
          f"{judged / max(cpu, 1e-9) / (5 * bus_cycles):.1f}× a saturated bus")
    print(f"reference again: {reference_us():.2f} µs")
