"""The scripted operator's cost per cycle: ``operator.read()`` (the loop's master) and
``operator.observe(t, tip)`` (what the person sees, after every cycle), the operator's share
of a simulated session (the issue's target: the whole session ≥ 20× faster than real time,
≈ 0.5 ms per cycle for everything, of which the operator ≲ 15–20 µs).

Per strategy (ppc: position axes; bpsc: speed axes, the joystick path), two measurements:

1. *in the loop*: the default session to the end of the task (seed 0, simulated time),
   both calls timed where the loop makes them;
2. *isolated*: what the operator saw in that session (time, measured tip, the task's
   progress) fed to a fresh operator and hand in a tight loop, three times. Its hand must
   be where it was in the session at every cycle (checked), so this is the same work
   without the rest of the loop sharing the caches.

Every figure is printed beside its ratio to a Pinocchio FK + frame Jacobian call timed in
the same run. Run: ``python -m bench operator``.
"""

from __future__ import annotations

import time

import numpy as np

from bench.reference import ratio, reference_us
from hardware.masters.sim_omni import SimOmni
from modelctl.clock import SimClock
from modelctl.loop.session import SessionOptions, build_session
from modelctl.operator.scripted import ScriptedOperator
from modelctl.scene.task import TaskState

STRATEGIES = ("ppc", "bpsc")
REPEATS = 3


def _session(strategy: str):
    """Run the default session, timing the operator; returns its inputs and outputs."""
    with build_session(SessionOptions(strategy=strategy, run_dir=None)) as session:
        op = session.operator
        assert op is not None
        task = session.task
        observe, read = op.observe, op.read
        seen, poses = [], []
        us_observe, us_read = [], []
        clock = time.perf_counter_ns

        def timed_observe(t: float, tip: np.ndarray) -> None:
            progress = tuple((p.red_cut, p.lost) for p in task.progress)
            tip = tip.copy()
            t0 = clock()
            observe(t, tip)
            us_observe.append(clock() - t0)
            seen.append((t, tip, progress))
            poses.append((op.hand.joints, op.hand.buttons))      # copies, no reading

        def timed_read():
            t0 = clock()
            state = read()
            us_read.append(clock() - t0)
            return state

        session.loop.p.observers = (timed_observe,)
        op.read = timed_read                       # the loop reads its master through this
        summary = session.run()
    return (session.scene, seen, poses, np.array(us_observe) / 1e3, np.array(us_read) / 1e3,
            summary)


def _isolated(scene, seen, poses, seed: int = 0) -> tuple[np.ndarray, bool]:
    """Replay what the operator saw through fresh ones; per-cycle observe + read, µs."""
    out = []
    same = True
    clock_ns = time.perf_counter_ns
    for _ in range(REPEATS):
        clock = SimClock()
        task = TaskState(scene)
        op = ScriptedOperator(SimOmni(clock), clock, task, seed=seed)
        for (t, tip, progress), (joints, buttons) in zip(seen, poses, strict=True):
            for p, (red_cut, lost) in zip(task.progress, progress, strict=True):
                p.red_cut, p.lost = red_cut, lost
            clock.sleep_until(t)
            t0 = clock_ns()
            op.observe(t, tip)
            op.read()
            out.append(clock_ns() - t0)
            same = (same and op.hand.buttons == buttons
                    and np.array_equal(op.hand.joints, joints))
    return np.array(out) / 1e3, same


def _line(label: str, us: np.ndarray, ref: float) -> str:
    med, p99 = float(np.median(us)), float(np.percentile(us, 99))
    return (f"  {label:<26} median {med:6.1f} µs ({ratio(med, ref)})  p99 {p99:7.1f} µs "
            f"({ratio(p99, ref)})  mean {float(us.mean()):6.1f} µs")


def main() -> None:
    ref = reference_us()
    print(f"reference (Pinocchio FK + frame Jacobian): {ref:.2f} µs")
    for strategy in STRATEGIES:
        scene, seen, poses, us_observe, us_read, summary = _session(strategy)
        print(f"{strategy}: {summary['cycles']} cycles, {summary['duration_s']:.1f} s simulated "
              f"in {summary['wall_s']:.1f} s wall, wires cut {summary['wires_cut']}")
        print(_line("in the loop: observe", us_observe, ref))
        print(_line("in the loop: read", us_read, ref))
        n = min(len(us_observe), len(us_read))
        print(_line("in the loop: observe+read", us_observe[:n] + us_read[:n], ref))
        iso, same = _isolated(scene, seen, poses)
        print(_line("isolated: observe+read", iso, ref))
        print(f"  isolated replay poses the hand as in the session: {'yes' if same else 'NO'}")
    print(f"reference again: {reference_us():.2f} µs")


if __name__ == "__main__":
    main()
