"""Cost of one cycle of each command strategy and of the input smoothing (thesis §6-7).

Per-call median µs over blocks of calls with a moving master (a 0.3 Hz sweep of every
Omni joint), beside the ratio to the reference (Pinocchio FK + frame Jacobian), and the
memory allocated per call in steady state (tracemalloc peak over 1000 calls, after a
warm-up): a strategy must not allocate arrays per cycle.
"""

from __future__ import annotations

import math
import time
import tracemalloc
from collections.abc import Callable

import numpy as np

from bench.reference import ratio, reference_us
from modelctl.model import RobotModel
from modelctl.resources import ARM_URDF, shipped_urdf
from modelctl.seams import DEADMAN, MasterState, SlaveState
from modelctl.smoothing import EWMA, THESIS_ALPHA
from modelctl.teleop_settings import load_teleop_settings
from strategies.registry import create

DT = 0.01
N = 2000


def _masters(n: int) -> list[MasterState]:
    out = []
    for k in range(n):
        s = math.sin(2 * math.pi * 0.3 * k * DT)
        out.append(MasterState(k * DT, np.array([0.5 * s, 0.8 + 0.3 * s, 0.7 + 0.3 * s,
                                                 0.5 * s, 0.0, 0.0]), DEADMAN))
    return out


def _per_call_us(fn: Callable[[int], object], calls: int = N, blocks: int = 15) -> float:
    for k in range(calls):
        fn(k)
    samples = []
    for _ in range(blocks):
        t0 = time.perf_counter_ns()
        for k in range(calls):
            fn(k)
        samples.append((time.perf_counter_ns() - t0) / calls / 1e3)
    return float(np.median(samples))


def _bytes_per_call(fn: Callable[[int], object], calls: int = 1000) -> float:
    for k in range(calls):
        fn(k)
    tracemalloc.start()
    tracemalloc.reset_peak()
    base = tracemalloc.get_traced_memory()[0]
    for k in range(calls):
        fn(k)
    current, peak = tracemalloc.get_traced_memory()
    tracemalloc.stop()
    return (current - base) / calls, peak - base


def main() -> None:
    urdf = shipped_urdf(ARM_URDF)
    model = RobotModel.from_urdf(urdf)
    settings = load_teleop_settings(urdf, required=True)
    ref = reference_us()
    masters = _masters(N)
    q0 = np.array([0.0, -0.6, 0.0, 1.6, 0.0])
    slave = SlaveState(0.0, q0.copy(), q0.copy(), 1.0, np.array(model.lower) + 0.01,
                       np.array(model.upper) - 0.01)
    print(f"reference (Pinocchio FK + frame Jacobian): {ref:.2f} µs")
    print("| per cycle | median µs | ratio | net bytes/call | peak bytes over 1000 calls |")
    print("|---|---:|---:|---:|---:|")
    for name in ("ppc", "bpsc", "hybrid"):
        s = create(name, model, settings.strategy(name), settings.where)
        s.engage(masters[0], slave)

        def cycle(k: int, s=s) -> object:
            return s.command(masters[k % N], slave, DT)

        us = _per_call_us(cycle)
        net, peak = _bytes_per_call(cycle)
        print(f"| {name}.command | {us:.2f} | {ratio(us, ref)} | {net:.1f} | {peak} |")
    f = EWMA(THESIS_ALPHA)
    f.reset(q0)
    us_in = [m.joints[:5].copy() for m in masters]

    def smooth(k: int) -> object:
        return f.step(us_in[k % N])

    us = _per_call_us(smooth)
    net, peak = _bytes_per_call(smooth)
    print(f"| EWMA.step (5 joints) | {us:.2f} | {ratio(us, ref)} | {net:.1f} | {peak} |")
