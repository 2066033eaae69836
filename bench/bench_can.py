"""PowerCube driver overhead per control cycle on the python-can virtual bus.

Measures (1) encoding the five extended step commands into the pre-built frames alone and
(2) a whole cyclic command — encode + send five step commands + match their five extended
ACKs + the start broadcast — against the simulated arm on the virtual bus (the simulator runs
in a thread of the same process, so its time is included), prints the bus budget, and
(3) the tracking lag of the cyclic step on one simulated module, with the horizon added to
the step time only (what the driver sends) and to both time and target (IPA/KTH). Figures
are printed beside their ratio to the reference call (bench/reference.py).
Run: ``python -m bench can``.
"""

from __future__ import annotations

import logging
import struct
import time

import numpy as np

from hardware.powercube import budget
from hardware.powercube import protocol as p
from hardware.powercube.arm import ArmConfig
from hardware.powercube.driver import DriverOptions
from hardware.powercube.sim import ModuleSpec, SimModule, start_simulated_arm

from .reference import ratio, reference_us

N_ENCODE = 20_000
N_CYCLES = 3_000


def _stats(samples_s: list[float]) -> str:
    a = np.array(samples_s) * 1e6
    return (f"mean {a.mean():.0f} µs, median {np.median(a):.0f} µs, p99 "
            f"{np.percentile(a, 99):.0f} µs, max {a.max():.0f} µs")


def tracking_lag(extrapolate: bool, *, dt: float = 0.01, horizon: float = 0.01,
                 vel: float = 0.3, cycles: int = 300) -> float:
    """Steady-state lag (s) of one simulated module following a ramp ``q(t) = vel · t``
    commanded once per ``dt`` as the cyclic step does: target ``q(t_k + dt)`` with step time
    ``dt + horizon`` (the driver), or target ``q(t_k + dt + horizon)`` with the same time
    (the IPA/KTH extrapolation). The lag is measured at the end of each cycle as
    ``(q(t) - x(t)) / vel``, averaged over the second half."""
    m = SimModule(ModuleSpec(1, max_vel=1.0))
    t_ms = round((dt + horizon) * 1000)
    lags = []
    for k in range(cycles):
        t = k * dt
        target = vel * (t + dt + (horizon if extrapolate else 0.0))
        m.handle(bytes((0x0B, 0x06)) + struct.pack("<fH", target, t_ms), t)
        m.advance(t + dt)
        lags.append((vel * (t + dt) - m.x) / vel)
    return float(np.mean(lags[cycles // 2:]))


def main() -> None:
    logging.getLogger("hardware.powercube").setLevel(logging.ERROR)
    ref = reference_us()
    print(f"reference (Pinocchio FK + frame Jacobian): {ref:.2f} µs")
    bufs = [bytearray((0x0B, 0x10, 0, 0, 0, 0, 0, 0)) for _ in range(5)]
    q = np.linspace(-0.1, 0.1, 5)
    t0 = time.perf_counter()
    for _ in range(N_ENCODE):
        for i, b in enumerate(bufs):
            p.pack_step_into(b, q[i], 20)
    enc = (time.perf_counter() - t0) / N_ENCODE
    print(f"encode 5 step frames in place: {enc * 1e6:.2f} µs per cycle ({N_ENCODE} cycles), "
          f"{ratio(enc * 1e6, ref)}")

    config = ArmConfig(options=DriverOptions(timeout=0.25, halt_wait=0.0, reset_wait=0.0))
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
              f"{_stats(samples)}; median {ratio(float(np.median(samples)) * 1e6, ref)}, "
              f"mean {ratio(float(np.mean(samples)) * 1e6, ref)}; "
              f"retries {drv.stats.retries}, clamped {drv.stats.clamped}")
        print(f"  -> {1 / np.mean(samples):.0f} cycles/s back to back")

    for dt in (0.01, 0.02):
        for h in (0.01, 0.1):
            lag_t = tracking_lag(False, dt=dt, horizon=h)
            lag_x = tracking_lag(True, dt=dt, horizon=h)
            print(f"tracking lag, dt {dt * 1e3:.0f} ms, horizon {h * 1e3:.0f} ms: horizon on the "
                  f"time only {lag_t * 1e3:.1f} ms, on time and target {lag_x * 1e3:.1f} ms")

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
