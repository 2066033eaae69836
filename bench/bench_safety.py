"""Safety-layer cost: table and sphere checks, the batch sphere check, the guard, the QP.

All on the shipped arm (``urdf/schunk_5dof.urdf`` and its ``.toml``). Single-call figures
are medians of blocks of calls (per-call time = block / calls); the guard in a stream is
timed per cycle over a scripted push of the cutter down and forward into the table,
where (with the QP) most cycles need a projection. Run: ``python -m bench safety``.
Targets (issue 10): guard without QP <= 10 us (median), a projected cycle <= 40 us, batch
sphere check >= 2e6 configurations/s in float64. Every time is printed beside its ratio to
a Pinocchio FK + frame Jacobian call timed in the same run (:mod:`bench.reference`).
"""

from __future__ import annotations

import time
from collections.abc import Callable

import numpy as np

from bench.reference import ratio, reference_us
from modelctl.config import load_config
from modelctl.kinematics import schunk
from modelctl.kinematics.chain import Chain
from modelctl.model import RobotModel
from modelctl.resources import ARM_URDF, shipped_urdf
from modelctl.safety import pruning
from modelctl.safety.guard import SafetyGuard
from modelctl.safety.solvers import make_solver
from modelctl.safety.spheres import SphereModel

DT = 0.01
N_BATCH = 100_000


def _per_call_us(fn: Callable[[], object], calls: int = 2000, blocks: int = 15) -> float:
    fn()
    samples = []
    for _ in range(blocks):
        t0 = time.perf_counter_ns()
        for _ in range(calls):
            fn()
        samples.append((time.perf_counter_ns() - t0) / calls / 1e3)
    return float(np.median(samples))


def _start() -> np.ndarray:
    """The stream's first configuration: the tcp 0.1 m above the table, pointing down."""
    return schunk.ik([0.40, 0.0, 0.10], 1.2)


def _push(q: np.ndarray) -> np.ndarray | None:
    """The next command of the stream from q: the tcp 1.5 mm forward and 1.5 mm down (at
    most 0.004 rad per joint), or None where the closed form has no solution."""
    target = schunk.position(q) + np.array([0.0015, 0.0, -0.0015])
    try:
        cmd = schunk.ik(target, q[1] + q[2] + q[3])
    except ValueError:
        return None
    return q + np.clip(cmd - q, -0.004, 0.004)


def _stream(guard: SafetyGuard, cycles: int = 400
            ) -> tuple[np.ndarray, dict[str, int], np.ndarray]:
    """Per-cycle guard time (us) pushing the tool down and forward into the table, its
    statuses, and the times of the projected cycles alone."""
    q = _start()
    times, statuses, projected = [], {}, []
    for _ in range(cycles):
        cmd = _push(q)
        if cmd is None:
            break
        t0 = time.perf_counter_ns()
        out, verdict = guard.filter(q, cmd, DT)
        times.append((time.perf_counter_ns() - t0) / 1e3)
        statuses[verdict.status.value] = statuses.get(verdict.status.value, 0) + 1
        if verdict.status.value == "projected" and len(times) > 10:
            projected.append(times[-1])
        q = out.copy()
    return np.array(times[10:]), statuses, np.array(projected)


def _replayed(guard: SafetyGuard, projected: int) -> float:
    """Median time of the projected cycles of :func:`_stream`'s commands, recorded first
    and then filtered back to back: what the guard costs without the stream's own IK
    between its calls (which evicts the guard's code and data from the caches)."""
    q = _start()
    commands = []
    for _ in range(400):
        cmd = _push(q)
        if cmd is None:
            break
        out, _ = guard.filter(q, cmd, DT)
        commands.append((q.copy(), cmd))
        q = out.copy()
    times = []
    for q_prev, cmd in commands:
        t0 = time.perf_counter_ns()
        _, verdict = guard.filter(q_prev, cmd, DT)
        if verdict.status.value == "projected":
            times.append((time.perf_counter_ns() - t0) / 1e3)
    assert len(times) >= projected // 2, "the replay should project as the stream did"
    return float(np.median(times))


def main() -> None:
    ref = reference_us()
    print(f"reference: Pinocchio FK + frame Jacobian {ref:.2f} us")
    urdf = shipped_urdf(ARM_URDF)
    model = RobotModel.from_urdf(urdf)
    config = load_config(urdf, required=True)
    guard = SafetyGuard.from_config(model, config, qp=False)
    spheres = guard.spheres
    assert spheres is not None
    print(f"Schunk 5-DOF: {spheres.size} spheres, {len(spheres.pair_i)} checked pairs "
          f"({spheres.candidate_pairs - len(spheres.pair_i)} of {spheres.candidate_pairs} "
          f"proven never to overlap, left out), {len(spheres.body_pairs)} link pairs")
    t0 = time.perf_counter()
    pruning._memo.clear()
    SphereModel.from_settings(model, config.safety.self_collision, config.path)
    print(f"  building the sphere model with the pruning proof: "
          f"{1e3 * (time.perf_counter() - t0):.0f} ms (once, when the guard is built)")

    q_prev = np.array([0.2, -0.6, 0.6, 0.3, 0.1])
    q = q_prev + 0.001
    state = guard.state
    table, selfc = guard.rules[2], guard.rules[3]
    state.evaluate(q, q_prev, DT)
    rows = [
        ("state: FK + sphere centres + pair margins", lambda: state.evaluate(q, q_prev, DT)),
        ("table rule margin (after the state)", lambda: table.margin(state)),
        ("sphere rule margin (after the state)", lambda: selfc.margin(state)),
        ("guard, no QP, accepted command", lambda: guard.filter(q_prev, q, DT)),
        ("guard, no QP, rejected (velocity)", lambda: guard.filter(q_prev, q_prev + 0.1, DT)),
    ]
    print("\nsingle configuration, median us per call")
    for name, fn in rows:
        t = _per_call_us(fn)
        print(f"  {name:<46} {t:8.2f}  ({ratio(t, ref)})")

    chain = Chain.from_model(model)
    Q = model.sample(np.random.default_rng(0), N_BATCH)
    print(f"\nbatch sphere check from configurations, N = {N_BATCH:,} (median of 5)")
    numpy_ref, _ = spheres._batch_min_numpy(chain, Q, np.float64, False)
    spheres.batch_min(chain, Q[:100])        # compile before timing
    for dtype in (np.float64, np.float32):
        for pairs in (True, False):
            times = []
            for _ in range(5):
                t0 = time.perf_counter()
                best, _ = spheres.batch_min(chain, Q, dtype, pairs=pairs)
                times.append(time.perf_counter() - t0)
            t = float(np.median(times))
            what = "margin + pair" if pairs else "margin only"
            per = t / N_BATCH * 1e6
            print(f"  {dtype.__name__:<8} {what:<14} {t:.3f} s  {N_BATCH / t:.3g} configurations/s"
                  f"  ({per * 1e3:.0f} ns each, {ratio(per, ref)}; max |error| vs the "
                  f"float64 numpy path {np.abs(best - numpy_ref).max():.1e} m)")
    times = []
    for _ in range(5):
        t0 = time.perf_counter()
        chain.forward(Q)
        times.append(time.perf_counter() - t0)
    print(f"  for scale: Chain.forward (N, nj, 3, 3) layout alone {np.median(times):.3f} s")

    print("\nguard in a stream, pushing the cutter into the table (us per cycle)")
    base, st, _ = _stream(guard)
    med = float(np.median(base))
    print(f"  {'no QP':<8} median {med:7.1f} ({ratio(med, ref)})  p90 "
          f"{np.percentile(base, 90):7.1f}  {st}")
    for solver in ("active_set", "daqp", "proxqp", "osqp"):
        g = SafetyGuard.from_config(model, config, qp=True, solver=solver)
        _stream(g, 40)                        # warm up
        t, st, proj_t = _stream(g)
        projected = st.get("projected", 0)
        med, pmed = float(np.median(t)), float(np.median(proj_t))
        print(f"  {solver:<8} median {med:7.1f} ({ratio(med, ref)})  p90 "
              f"{np.percentile(t, 90):7.1f}  projected cycles: median {pmed:7.1f} "
              f"({ratio(pmed, ref)})  {st}  ({projected} of {sum(st.values())} projected)")
        if solver == "active_set":
            again = _replayed(g, proj_t.size)
            print(f"  {'':<8} the same commands again, back to back (no IK between the "
                  f"cycles): projected cycles median {again:7.1f} ({ratio(again, ref)})")

    print("\nQP solve alone (5 variables, the guard's rows), median us")
    g = SafetyGuard.from_config(model, config, qp=True)
    q0 = _start()
    cmd = q0 + np.array([0.0, 0.06, 0.0, 0.0, 0.0])
    prev = g._prev_state(q0, 1.0)
    proj = g.projection
    assert proj is not None
    proj.step(prev, cmd)
    args = (proj.w, proj.c, proj.G, proj.h, proj.lb, proj.ub)
    for solver in ("active_set", "daqp", "proxqp", "osqp"):
        s = make_solver(solver, model.nv, proj.m, 1e-7)
        warm = _per_call_us(lambda s=s: s.solve(*args), calls=300, blocks=9)

        def fresh(solver=solver) -> None:
            make_solver(solver, model.nv, proj.m, 1e-7).solve(*args)

        setup = _per_call_us(fresh, calls=100, blocks=9)
        print(f"  {solver:<8} set up once, solve: {warm:7.1f} ({ratio(warm, ref)})   "
              f"set up + solve: {setup:7.1f}")
    print(f"\nreference timed again at the end: {reference_us():.2f} us (the ratios above use "
          f"the first, {ref:.2f} us; the machine's load changes within a run)")
