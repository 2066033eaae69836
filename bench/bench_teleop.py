"""The teleoperation pipeline's compute per cycle (issue 7): master read → strategy →
smoothing → rate limit → guard, i.e. everything before the frames go to the bus (the
frame encoding itself, 0.85 µs, is in ``python -m bench can``).

Two measurements, QP off and on:

1. *in the loop*: a scripted-operator session on the simulated arm in simulated time (30 s
   of simulated time): the simulated modules on the lockstep wire, the bus monitor and the
   log in the loop's own thread (cache and interpreter state shared with them); the loop's
   own per-cycle timing;
2. *isolated*: the master readings and measured positions of that session replayed through
   the same strategy, smoothing and guard objects in a tight loop: the pipeline's own cost.

Targets (issue 7): median ≤ 100 µs, p99 ≤ 250 µs with the QP off. Every figure is printed
beside its ratio to a Pinocchio FK + frame Jacobian call timed in the same run.
Run: ``python -m bench teleop``.
"""

from __future__ import annotations

import time

import numpy as np

from bench.reference import ratio, reference_us
from modelctl.loop.session import SessionOptions, build_session
from modelctl.seams import MasterState, SlaveState

SECONDS = 30.0


def _stats(us: np.ndarray) -> tuple[float, float, float]:
    return float(np.median(us)), float(np.percentile(us, 99)), float(us.max())


def _isolated(session, masters: np.ndarray, buttons: np.ndarray, measured: np.ndarray,
              repeats: int = 3) -> np.ndarray:
    """Replay the session's inputs through its strategy, smoothing and guard."""
    loop = session.loop
    p = loop.p
    nv = loop.nv
    ms = MasterState(0.0, np.zeros(masters.shape[1]), 0)
    q_sent = measured[0].copy()
    slave = SlaveState(0.0, measured[0].copy(), q_sent, np.inf, loop._lower, loop._upper)
    cmd = np.zeros(nv)
    step = np.zeros(nv)
    dmax = loop._vmax * p.settings.period
    out = np.empty(len(masters) * repeats)
    engaged = False
    k = 0
    for _ in range(repeats):
        for i in range(len(masters)):
            t0 = time.perf_counter_ns()
            ms.joints[:] = masters[i]
            ms.buttons = int(buttons[i])
            slave.q[:] = measured[i]
            if ms.deadman:
                if not engaged:
                    engaged = True
                    p.strategy.engage(ms, slave)
                    p.smoother.reset(q_sent)
                cmd[:] = p.smoother.step(p.strategy.command(ms, slave, p.settings.period))
                np.subtract(cmd, q_sent, out=step)
                np.clip(step, -dmax, dmax, out=step)
                np.add(q_sent, step, out=cmd)
                np.clip(cmd, loop._lower, loop._upper, out=cmd)
                q, _ = p.guard.filter(q_sent, cmd, p.settings.period)
                q_sent[:] = q
            else:
                engaged = False
            out[k] = (time.perf_counter_ns() - t0) / 1e3
            k += 1
    return out


def main() -> None:
    ref = reference_us()
    print(f"reference (Pinocchio FK + frame Jacobian): {ref:.2f} µs")
    for qp in (False, True):
        opts = SessionOptions(qp=qp, duration=SECONDS, run_dir=None)
        with build_session(opts) as session:
            rec_m, rec_b, rec_q = [], [], []

            def record(loop, rec_m=rec_m, rec_b=rec_b, rec_q=rec_q) -> None:
                rec_m.append(loop.master_joints.copy())
                rec_b.append(loop.buttons)
                rec_q.append(loop.q_meas.copy())

            session.loop.p.watchers = (record,)
            summary = session.run()
            in_loop = session.loop.timing.compute_s[1:] * 1e6
            iso = _isolated(session, np.array(rec_m), np.array(rec_b), np.array(rec_q))
        label = "QP on " if qp else "QP off"
        for name, us in (("in the loop", in_loop), ("isolated", iso)):
            med, p99, mx = _stats(us)
            print(f"{label} {name:<12} median {med:7.1f} µs ({ratio(med, ref)})  "
                  f"p99 {p99:7.1f} µs ({ratio(p99, ref)})  max {mx:8.1f} µs  "
                  f"[{len(us)} cycles]")
        print(f"{label} session: {summary['cycles']} cycles, {summary['wall_s']:.1f} s wall, "
              f"verdicts {summary['status_counts']}")
    print(f"reference again: {reference_us():.2f} µs")


if __name__ == "__main__":
    main()
