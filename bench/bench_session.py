"""A whole session in simulated time (issue 18): how many times faster than real time.

The main job as ``modelctl teleop`` runs it by default (scripted operator, simulated arm
on the lockstep wire, bus monitor, scene; no run folder), once per strategy: the loop's
wall time (``wall_s``: the cycles, after the start-up and warm-up), the simulated time,
their ratio, and the wall time per cycle beside its ratio to the FK + Jacobian reference.
Then, for ppc, where a cycle's time goes: each part timed where the loop calls it (the
timers add about a microsecond each). Target: the default session at least 20× faster
than real time (its 70 s task in ≤ 3.5 s of loop wall time).
Run: ``python -m bench session``.
"""

from __future__ import annotations

import collections
import time
from collections.abc import Callable
from typing import Any

from bench.reference import ratio, reference_us
from modelctl.loop.session import SessionOptions, build_session

STRATEGIES = ("ppc", "bpsc", "hybrid")


def _timed(store: dict[str, float], key: str, fn: Callable[..., Any]) -> Callable[..., Any]:
    def timed(*args: Any, **kwargs: Any) -> Any:
        t0 = time.perf_counter()
        try:
            return fn(*args, **kwargs)
        finally:
            store[key] += time.perf_counter() - t0
    return timed


def main() -> None:
    ref = reference_us()
    print(f"reference (Pinocchio FK + frame Jacobian): {ref:.2f} µs")
    for strategy in STRATEGIES:
        with build_session(SessionOptions(strategy=strategy, run_dir=None,
                                          duration=600.0)) as s:
            summary = s.run()
        per = summary["wall_s"] / summary["cycles"] * 1e6
        print(f"{strategy}: {summary['duration_s']:.2f} s simulated in {summary['wall_s']:.2f} s "
              f"= {summary['duration_s'] / summary['wall_s']:.1f}× real time; {per:.0f} µs per "
              f"cycle ({ratio(per, ref)}); wires {summary['wires_cut']}, unsafe "
              f"{summary['unsafe_commands']}; compute median "
              f"{summary['cycle_compute_us']['median']:.0f} µs, p99 "
              f"{summary['cycle_compute_us']['p99']:.0f} µs")
    parts: dict[str, float] = collections.defaultdict(float)
    with build_session(SessionOptions(run_dir=None, duration=600.0)) as s:
        p = s.loop.p
        p.arm.send = _timed(parts, "arm exchange (driver, lockstep wire, modules)",
                            p.arm.send)
        p.monitor.poll = _timed(parts, "bus monitor", p.monitor.poll)
        p.contact.touching = _timed(parts, "contact (knock-over)", p.contact.touching)
        p.guard.filter = _timed(parts, "guard", p.guard.filter)
        p.strategy.command = _timed(parts, "strategy", p.strategy.command)
        p.master.read = _timed(parts, "master read", p.master.read)
        p.observers = [_timed(parts, "operator observes", o) for o in p.observers]
        summary = s.run()
    n = summary["cycles"]
    total = summary["wall_s"] / n * 1e6
    print(f"where a ppc cycle's {total:.0f} µs go (µs per cycle):")
    for key, value in sorted(parts.items(), key=lambda kv: -kv[1]):
        us = value / n * 1e6
        print(f"  {key:46s} {us:7.1f}  ({ratio(us, ref)})")
    rest = total - sum(parts.values()) / n * 1e6
    print(f"  {'the rest (loop, smoothing, tip, task, log)':46s} {rest:7.1f}  ({ratio(rest, ref)})")
    print(f"reference again: {reference_us():.2f} µs")
