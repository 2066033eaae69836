"""The bus monitor in its own process, fed faster than any bus: its capacity in saturated
1 Mbit/s buses.

The frames of the main job's session, as they were on its bus (recorded in simulated time
from a tap on the lockstep wire: the driver's step commands, the modules' ACKs, the start
broadcasts, the gripper's traffic), are handed to the monitor (``python -m
modelctl.monitor.process``: its own interpreter, model, collision geometry and loopcan
handle) in their order and as fast as it takes them: the bench serves the loopcan channel
itself and writes each frame as soon as the monitor's socket has room, so the monitor never
waits for a frame. The monitor judges every configuration (one per step frame: without
SYNC_MOTION each module moves at its own frame) and the motion between them. Measured: the
monitor process's CPU time (``/proc``) while it judges the recording, and what it judged.
A saturated 1 Mbit/s bus carries 702 cycles of the driver's mix per second (worst-case
stuffing), 3,509 configurations to judge. Target (issue 18): ≥ 10× a saturated bus in
configurations judged per second. Run: ``python -m bench monitor_process``.
"""

from __future__ import annotations

import os
import socket
import time
from pathlib import Path
from typing import Any

from bench.reference import ratio, reference_us
from hardware.loopcan import frames
from hardware.loopcan.address import socket_address
from hardware.powercube import budget
from hardware.powercube import protocol as p
from modelctl.loop.session import SessionOptions, build_session
from modelctl.monitor.process import MonitorConfig, MonitorProcess
from modelctl.resources import ARM_URDF, shipped_urdf

IDS = (1, 2, 3, 4, 5)


def _recorded_session() -> tuple[list[tuple[int, bytes]], tuple[Any, ...]]:
    """Every frame of the default session's bus, in order (a tap on the lockstep wire),
    and the scene's obstacles (the stations), as the monitor's configuration takes them."""
    with build_session(SessionOptions(run_dir=None, monitor=False)) as s:
        assert s.sim is not None
        tap = s.sim.open_bus()
        s.run()
        got = tap.recv_all(0.0)
        boxes = tuple((b.name, b.pose.tolist(), b.size.tolist()) for b in s.scene.obstacles)
    return [(m.arbitration_id, bytes(m.data)) for m in got if not m.is_error_frame], boxes


def _cpu_s(pid: int) -> float:
    fields = Path(f"/proc/{pid}/stat").read_text().rsplit(")", 1)[1].split()
    return (int(fields[11]) + int(fields[12])) / os.sysconf("SC_CLK_TCK")


def main() -> None:
    ref = reference_us()
    print(f"reference (Pinocchio FK + frame Jacobian): {ref:.2f} µs")
    w = budget.frame_bits_worst
    bus_cycles = 1_000_000 / (5 * w(8) + 5 * w(8) + w(2))
    demand = 5 * bus_cycles
    print(f"saturated 1 Mbit/s bus (worst-case stuffing): {bus_cycles:.0f} cycles/s, "
          f"{demand:.0f} configurations to judge per second")
    recorded, boxes = _recorded_session()
    steps = sum(1 for arb, d in recorded if arb & p.ID_BASE_MASK == p.ID_PUT and len(d) == 8
                and d[0] == p.Cmd.SET_MOVE)
    channel = f"bench-monitor-{os.getpid()}"
    server = socket.socket(socket.AF_UNIX, socket.SOCK_SEQPACKET)
    server.bind(socket_address(channel))
    server.listen(1)
    monitor = MonitorProcess(MonitorConfig(urdf=str(shipped_urdf(ARM_URDF)),
                                           bus={"interface": "loopcan", "channel": channel},
                                           joint_ids=IDS, table_height=0.0, obstacles=boxes,
                                           silence_timeout=600.0))
    conn, _ = server.accept()
    try:
        packets = [frames.encode_parts(0.0, arb, 0, d) for arb, d in recorded]
        cpu0 = _cpu_s(monitor.pid)
        t0 = time.perf_counter()
        for k, packet in enumerate(packets):
            conn.send(packet)      # blocks while the monitor's socket is full
            if k % 2000 == 0:
                monitor.poll()
        # the monitor has all but what its socket buffer holds; let it finish those
        time.sleep(0.5)
        cpu = _cpu_s(monitor.pid) - cpu0
        feed_s = time.perf_counter() - t0
        summary = monitor.finish() or {}
    finally:
        conn.close()
        server.close()
    judged = int(summary.get("commands_judged", 0))
    per = cpu / max(judged, 1) * 1e6
    capacity = judged / max(cpu, 1e-9)
    print(f"recorded session: {len(recorded)} frames, {steps} step commands; fed in "
          f"{feed_s:.1f} s")
    print(f"judged {judged} configurations ({summary.get('exact_evaluations')} evaluated "
          f"exactly, {summary.get('certified_by_bound')} certified by the motion bound), "
          f"unsafe {summary.get('unsafe_commands')}, with {cpu:.2f} s of the monitor's CPU")
    print(f"{per:.1f} µs of CPU per configuration ({ratio(per, ref)}): capacity "
          f"{capacity:.0f} configurations/s = {capacity / demand:.1f}× a saturated bus")
    print(f"reference again: {reference_us():.2f} µs")
