"""Real-time sessions on the real clock (issue 18): ``modelctl teleop --realtime``.

The scripted operator read by a 1 kHz servo thread, the simulated arm in its own process on
the loopcan wire (every frame's bit time at 1 Mbit/s, 0.5 ms module reply latency), the bus
monitor in its own process. Each case is a fresh ``modelctl teleop`` process; printed per
case: cycles, wires cut, the halt (if any), missed deadlines (count and share of cycles),
period jitter, the whole cycle (master read to the last bookkeeping, what the deadline
covers), the critical path (master read to the arm's replies in), the compute (master
read to the command handed to the driver) and the scheduling the loop was granted.

Cases: the whole task at 100 Hz; the same while a Python busy loop keeps one core busy;
30 s at 250 Hz; the whole task at 100 Hz without real-time scheduling
(``--scheduling normal``).
Targets: 100 Hz with no halt, misses ≤ 0.1 %, period jitter p99 ≤ 1 ms, also with a busy
core; 250 Hz with no halt. Run: ``python -m bench realtime`` (about 5 minutes).
"""

from __future__ import annotations

import json
import subprocess
import sys
from typing import Any

from bench.reference import ratio, reference_us

CASES: tuple[tuple[str, list[str], bool], ...] = (
    ("100 Hz, whole task", [], False),
    ("100 Hz, whole task, one core busy", [], True),
    ("250 Hz, 30 s", ["--rate", "250", "--duration", "30"], False),
    ("100 Hz, whole task, no real-time scheduling", ["--scheduling", "normal"], False),
)


def _busy() -> subprocess.Popen[bytes]:
    return subprocess.Popen([sys.executable, "-c", "while True: pass"])


def run_case(args: list[str], busy: bool) -> dict[str, Any]:
    hog = _busy() if busy else None
    try:
        out = subprocess.run([sys.executable, "-m", "modelctl", "teleop", "--realtime",
                              "--no-log", "--quiet", "--json", *args],
                             capture_output=True, text=True, timeout=900)
    finally:
        if hog is not None:
            hog.kill()
            hog.wait()
    if not out.stdout.strip():
        raise SystemExit(f"bench realtime: the session printed nothing: {out.stderr[-500:]}")
    return dict(json.loads(out.stdout))


def _us(d: dict[str, Any], ref: float) -> str:
    if d["median"] is None:
        return "-"
    return (f"median {d['median']:.0f} µs ({ratio(d['median'], ref)}), p99 {d['p99']:.0f} µs, "
            f"max {d['max']:.0f} µs")


def main() -> None:
    ref = reference_us()
    print(f"reference (Pinocchio FK + frame Jacobian): {ref:.2f} µs")
    for name, args, busy in CASES:
        s = run_case(args, busy)
        cycles = s["cycles"]
        misses = s["deadline_misses"]
        halt = s["halt"]["message"] if s["halt"] else "none"
        print(f"\n{name}: {cycles} cycles ({s['duration_s']:.1f} s), wires {s['wires_cut']}, "
              f"unsafe {s['unsafe_commands']}, end {s['end']}, halt {halt}")
        print(f"  missed deadlines {misses} ({100.0 * misses / max(cycles, 1):.3f} %), "
              f"scheduling {s['scheduling']}")
        print(f"  period jitter  {_us(s['period_jitter_us'], ref)}")
        print(f"  whole cycle    {_us(s['cycle_us'], ref)}")
        print(f"  critical path  {_us(s['cycle_critical_us'], ref)}")
        print(f"  compute        {_us(s['cycle_compute_us'], ref)}")
    print(f"\nreference again: {reference_us():.2f} µs")
