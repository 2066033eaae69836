"""PowerCube driver overhead per control cycle on the python-can virtual bus.

Measures (1) encoding the five extended step commands into the pre-built frames alone and
(2) a whole cyclic command — encode + send five step commands + match their five extended
ACKs + the start broadcast — against the simulated arm on the virtual bus (the simulator runs
in a thread of the same process, so its time is included), and prints the bus budget.
Run: ``python -m bench can``.
"""

from __future__ import annotations

import logging
import time

import numpy as np

from hardware.powercube import budget
from hardware.powercube import protocol as p
from hardware.powercube.arm import ArmConfig
from hardware.powercube.driver import DriverOptions
from hardware.powercube.sim import start_simulated_arm

N_ENCODE = 20_000
N_CYCLES = 3_000


def _stats(samples_s: list[float]) -> str:
    a = np.array(samples_s) * 1e6
    return (f"mean {a.mean():.0f} µs, median {np.median(a):.0f} µs, p99 "
            f"{np.percentile(a, 99):.0f} µs, max {a.max():.0f} µs")


def main() -> None:
    logging.getLogger("hardware.powercube").setLevel(logging.ERROR)
    bufs = [bytearray((0x0B, 0x10, 0, 0, 0, 0, 0, 0)) for _ in range(5)]
    q = np.linspace(-0.1, 0.1, 5)
    t0 = time.perf_counter()
    for _ in range(N_ENCODE):
        for i, b in enumerate(bufs):
            p.pack_step_into(b, q[i], 20)
    enc = (time.perf_counter() - t0) / N_ENCODE
    print(f"encode 5 step frames in place: {enc * 1e6:.2f} µs per cycle ({N_ENCODE} cycles)")

    config = ArmConfig(options=DriverOptions(timeout=0.25))
    with start_simulated_arm(config=config) as session:
        arm = session.arm
        q0 = arm.read().q
        samples = []
        for k in range(N_CYCLES):
            q = q0 + 0.01 * np.sin(0.01 * k)
            t0 = time.perf_counter()
            arm.send(q, 0.01)
            samples.append(time.perf_counter() - t0)
        drv = arm.driver
        assert drv is not None
        print(f"cyclic command, 5 joints, virtual bus + simulator ({N_CYCLES} cycles): "
              f"{_stats(samples)}; retries {drv.stats.retries}, clamped {drv.stats.clamped}")
        print(f"  -> {1 / np.mean(samples):.0f} cycles/s back to back")

    frames = [p.encode_move_step(j, 0.1 * j, 0.02, True) for j in range(1, 6)]
    exact = sum(budget.frame_bits_exact(a, d) for a, d in frames)
    acks = sum(budget.frame_bits_exact(0x0A0 + j, bytes.fromhex("0B 10") + bytes(6))
               for j in range(1, 6))
    start = budget.frame_bits_exact(*p.encode_start_motion_all())
    print(f"one cycle on the wire, exact bits for a sample cycle: {exact + acks + start} "
          f"(worst case {budget.cycle_budget(5, 1_000_000).bits})")
    print("bus budget, 5 joints (worst-case stuffing):")
    print(budget.format_table(5))
    print("with the gripper polled each cycle (GET 0x62 + reply):")
    print(budget.format_table(5, extra_dlcs=(2, 8)))
