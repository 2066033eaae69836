"""Cost of one master reading in the loop: the simulated Omni, replay, a scripted pose.

Per-call µs of ``read()`` (and of ``set_stylus``, what a scripted operator calls every
cycle), timed in blocks of ``BLOCK`` calls on a :class:`modelctl.clock.SimClock` advanced
1 ms per call, the methods interleaved block by block; median, p10, p90 over ``ROUNDS``
blocks, each beside its ratio to the shared reference (Pinocchio FK + frame Jacobian).
The Omni through OpenHaptics is not timed: there is no device here.
Run: ``python -m bench masters``.
"""

from __future__ import annotations

import tempfile
import time
from collections.abc import Callable
from pathlib import Path

import numpy as np

from bench.reference import ratio, reference_us
from hardware.masters import ReplayMaster, SimOmni, write_replay_csv
from modelctl.clock import SimClock

BLOCK = 500
ROUNDS = 40
SAMPLES = 60_000       # a one-minute recording at 1 kHz


def _timed(fn: Callable[[], object], clock: SimClock) -> float:
    t0 = time.perf_counter_ns()
    for _ in range(BLOCK):
        clock.sleep(1e-3)
        fn()
    return (time.perf_counter_ns() - t0) / BLOCK / 1e3


def main() -> None:
    ref = reference_us()
    with tempfile.TemporaryDirectory() as tmp:
        path = Path(tmp) / "rec.csv"
        t = np.arange(SAMPLES) * 1e-3
        rng = np.random.default_rng(0)
        joints = np.cumsum(rng.normal(0, 1e-4, (SAMPLES, 6)), axis=0)
        t0 = time.perf_counter()
        write_replay_csv(path, zip(t, joints, (np.arange(SAMPLES) // 500) % 4, strict=True))
        t_write = time.perf_counter() - t0
        clocks = {k: SimClock() for k in ("sim", "sim_real", "replay", "stylus", "clock")}
        t0 = time.perf_counter()
        replay = ReplayMaster(path, clock=clocks["replay"], loop=True)
        t_load = time.perf_counter() - t0
    sim = SimOmni(clocks["sim"])
    sim_real = SimOmni(clocks["sim_real"], realistic=True, seed=1)
    scripted = SimOmni(clocks["stylus"])
    home = scripted.stylus()
    k = [0]

    def pose() -> None:
        k[0] += 1
        scripted.set_stylus(home + 0.02 * np.array([np.sin(k[0] * 1e-3), 0.0, 0.0]))
        scripted.read()

    methods = {
        "SimOmni.read (exact)": (sim.read, clocks["sim"]),
        "SimOmni.read (realistic: quantised, gimbal noise)": (sim_real.read, clocks["sim_real"]),
        f"ReplayMaster.read ({SAMPLES} samples, loop)": (replay.read, clocks["replay"]),
        "SimOmni.set_stylus (IK) + read": (pose, clocks["stylus"]),
        "SimClock.sleep alone (the harness)": (lambda: None, clocks["clock"]),
    }
    for fn, clock in methods.values():
        _timed(fn, clock)
    samples: dict[str, list[float]] = {name: [] for name in methods}
    for _ in range(ROUNDS):
        for name, (fn, clock) in methods.items():
            samples[name].append(_timed(fn, clock))
    print(f"reference (Pinocchio FK + frame Jacobian): {ref:.2f} µs")
    print("| call | median µs | p10 µs | p90 µs | median / ref |")
    print("|---|---:|---:|---:|---:|")
    for name, v in samples.items():
        a = np.array(v)
        med = float(np.median(a))
        print(f"| {name} | {med:.2f} | {np.percentile(a, 10):.2f} | "
              f"{np.percentile(a, 90):.2f} | {ratio(med, ref)} |")
    print(f"write_replay_csv, {SAMPLES} samples: {t_write:.3f} s; "
          f"ReplayMaster load (read + check): {t_load:.3f} s")
