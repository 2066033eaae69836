"""Cost per cycle of the Cartesian strategy and of the velocity damper (issue 20).

- ``cartesian.command``: a stylus sweep (0.3 Hz on every Omni joint, as ``bench
  strategies``) from an engage pose with the elbow bent, and the same sweep from the
  stretched start pose q = 0 (the singular set: damped least-squares cycles); per-call
  median µs over blocks of calls, the share of cycles each solver took, and the memory
  allocated per call (tracemalloc, after a warm-up);
- the damper: the guard per cycle with and without ``[damper]`` on the table push of
  ``bench safety`` (the cutter driven down and forward into the table, QP off and on),
  and the damper rule's exact judgement (``margin``) alone.

Every time is printed beside its ratio to a Pinocchio FK + frame Jacobian call timed in
the same run (:mod:`bench.reference`). Run: ``python -m bench cartesian``.
"""

from __future__ import annotations

import math
import time
from collections import Counter

import numpy as np

from bench.bench_safety import _stream
from bench.bench_strategies import _bytes_per_call, _per_call_us
from bench.reference import ratio, reference_us
from modelctl.config import load_config
from modelctl.model import RobotModel
from modelctl.resources import ARM_URDF, shipped_urdf
from modelctl.safety.guard import SafetyGuard
from modelctl.seams import DEADMAN, MasterState, SlaveState
from modelctl.teleop_settings import load_teleop_settings
from strategies.registry import create

DT = 0.01
N = 2000


def _masters(n: int) -> list[MasterState]:
    """A 0.3 Hz sweep of every Omni joint around the pen grip (θ3 absolute)."""
    out = []
    for k in range(n):
        s = math.sin(2 * math.pi * 0.3 * k * DT)
        out.append(MasterState(k * DT, np.array([0.4 * s, 0.87 + 0.2 * s, 1.09 + 0.2 * s,
                                                 0.3 * s, 0.78 + 0.3 * s, 0.5 * s]),
                               DEADMAN))
    return out


def _strategy(model: RobotModel, ref: float) -> None:
    settings = load_teleop_settings(model.urdf.path, required=True)
    masters = _masters(N)
    print("| cartesian.command | median µs | ratio | cycles: closed form / dls | "
          "net bytes/call | peak bytes over 1000 calls |")
    print("|---|---:|---:|---:|---:|---:|")
    for label, q0 in (("elbow bent (q3 = 1.0)", [0.2, -0.9, 1.0, 1.1, 0.3]),
                      ("from the stretched start pose q = 0", [0.0] * 5)):
        q0 = np.array(q0)
        s = create("cartesian", model, settings.strategy("cartesian"), settings.where)
        slave = SlaveState(0.0, q0.copy(), q0.copy(), 1.0, np.array(model.lower) + 0.01,
                           np.array(model.upper) - 0.01)
        s.engage(masters[0], slave)
        modes: Counter[str] = Counter()

        def cycle(k: int, s=s, slave=slave, modes=modes) -> object:
            q = s.command(masters[k % N], slave, DT)
            modes[s.mode] += 1
            return q

        # the sweep from the start pose leaves it within a few cycles: its first second
        # (100 cycles) is timed apart below, from fresh engages at q = 0
        us = _per_call_us(cycle, blocks=9)
        net, peak = _bytes_per_call(cycle)
        total = sum(modes.values())
        share = (f"{100 * modes['closed_form'] / total:.0f} % / "
                 f"{100 * modes['dls'] / total:.0f} %")
        print(f"| {label} | {us:.1f} | {ratio(us, ref)} | {share} | {net:.1f} | {peak} |")
    # the first cycles from q = 0, where the damped least squares run
    s = create("cartesian", model, settings.strategy("cartesian"), settings.where)
    q0 = np.zeros(5)
    slave = SlaveState(0.0, q0.copy(), q0.copy(), 1.0, np.array(model.lower) + 0.01,
                       np.array(model.upper) - 0.01)
    times, modes = [], Counter()
    for _ in range(20):
        s.engage(masters[0], slave)
        for k in range(1, 101):
            t0 = time.perf_counter_ns()
            s.command(masters[k], slave, DT)
            times.append((time.perf_counter_ns() - t0) / 1e3)
            modes[s.mode] += 1
    us = float(np.median(times))
    print(f"| first second from q = 0 (20 engages) | {us:.1f} | {ratio(us, ref)} | "
          f"{modes['closed_form']} / {modes['dls']} cycles | – | – |")


def _damper(model: RobotModel, ref: float) -> None:
    config = load_config(model.urdf.path)
    print("\n| guard per cycle, table push (400 cycles) | median µs | ratio | p99 µs | "
          "statuses |")
    print("|---|---:|---:|---:|---|")
    for qp in (False, True):
        for damper in (False, True):
            guard = SafetyGuard.from_config(model, config, qp=qp, damper=damper)
            guard.warm_up(np.zeros(model.nv), DT)
            _stream(guard, 60)
            runs = [_stream(guard) for _ in range(5)]
            times = np.concatenate([r[0] for r in runs])
            us = float(np.median(times))
            label = f"QP {'on' if qp else 'off'}, damper {'on' if damper else 'off'}"
            print(f"| {label} | {us:.1f} | {ratio(us, ref)} | "
                  f"{float(np.percentile(times, 99)):.1f} | {runs[0][1]} |")
    guard = SafetyGuard.from_config(model, config, qp=False, damper=True)
    assert guard.damper is not None
    state = guard.state
    q_prev = np.array([0.0, -0.9, 1.2, 0.5, 0.0])
    qs = [q_prev + np.array([0.004, 0.002, -0.002, 0.001, 0.0]) * math.sin(0.1 * k)
          for k in range(N)]
    state.evaluate(qs[0], q_prev, DT)
    damper = guard.damper

    def margin(k: int) -> object:
        state.evaluate(qs[k % N], q_prev, DT)
        return damper.margin(state)

    def evaluate(k: int) -> object:
        return state.evaluate(qs[k % N], q_prev, DT)

    both = _per_call_us(margin, blocks=9)
    alone = _per_call_us(evaluate, blocks=9)
    us = both - alone
    print(f"\nthe damper's exact judgement (margin, {damper.size} distances, q_prev fixed): "
          f"{us:.1f} µs ({ratio(us, ref)}) beyond the state's evaluation ({alone:.1f} µs)")


def main() -> None:
    model = RobotModel.from_urdf(shipped_urdf(ARM_URDF))
    ref = reference_us()
    print(f"reference (Pinocchio FK + frame Jacobian): {ref:.2f} µs")
    _strategy(model, ref)
    _damper(model, ref)
