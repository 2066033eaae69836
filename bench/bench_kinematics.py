"""Kinematics cost: closed-form Schunk FK+Jacobian vs Pinocchio vs the numpy Chain.

Tool frame ``tcp`` of the shipped ``schunk_5dof.urdf``. Two regimes:

* single call: one (5,) configuration per call; calls are timed in blocks of
  ``BLOCK`` and the per-call figure is block time / ``BLOCK`` (median, p10, p90 over
  blocks), the methods interleaved block by block so drift hits them alike;
* vectorised: ``N`` = 1e5 configurations from ``model.sample(default_rng(0), N)``; the
  analytic and Chain paths take the (N, 5) array in one call, Pinocchio loops in Python.

Before any timing the methods are checked to agree (max abs difference < ``TOL``) on the
tcp position and the 3x5 position Jacobian, and on the full pose where both give it.
Run: ``python -m bench kinematics``.
"""

from __future__ import annotations

import time
from collections.abc import Callable

import numpy as np
import pinocchio as pin

from modelctl.kinematics import schunk
from modelctl.kinematics.chain import Chain
from modelctl.model import (
    LOCAL_WORLD_ALIGNED,
    RobotModel,
    forward,
    frame_pose,
    position_jacobian,
)
from modelctl.resources import ARM_URDF, shipped_urdf

N = 100_000
TOL = 1e-9
BLOCK = 200          # calls per timed block (single call)
ROUNDS = 60          # timed blocks per method (single call)
REPEATS_NUMPY = 7    # timed repeats of the vectorised numpy paths
REPEATS_LOOP = 5     # timed repeats of the Pinocchio Python loop over N

Call = Callable[[], object]


def _block_ns(fn: Call, calls: int) -> int:
    t0 = time.perf_counter_ns()
    for _ in range(calls):
        fn()
    return time.perf_counter_ns() - t0


def _single(methods: dict[str, Call]) -> dict[str, np.ndarray]:
    """Per-call µs of each method, one sample per block, the methods interleaved."""
    for fn in methods.values():        # warm-up
        _block_ns(fn, BLOCK)
    samples: dict[str, list[float]] = {name: [] for name in methods}
    for _ in range(ROUNDS):
        for name, fn in methods.items():
            samples[name].append(_block_ns(fn, BLOCK) / BLOCK / 1e3)
    return {name: np.array(v) for name, v in samples.items()}


def _total_s(fn: Call, repeats: int) -> np.ndarray:
    out = []
    for _ in range(repeats):
        t0 = time.perf_counter_ns()
        fn()
        out.append((time.perf_counter_ns() - t0) / 1e9)
    return np.array(out)


def _maxdiff(a: np.ndarray, b: np.ndarray) -> float:
    return float(np.max(np.abs(np.asarray(a) - np.asarray(b))))


def _agree(what: str, a: np.ndarray, b: np.ndarray) -> float:
    d = _maxdiff(a, b)
    assert d < TOL, f"{what}: max abs difference {d:.3g} >= {TOL:g}; not the same quantity"
    return d


def main() -> None:
    model = RobotModel.from_urdf(shipped_urdf(ARM_URDF))
    fid = model.frame_id("tcp")
    ws = model.workspace()
    chain = Chain.from_model(model)
    joint, local = chain.frame_point(model, fid)
    local_k = local[None, :]
    Q = model.sample(np.random.default_rng(0), N)
    assert model.pin.nq == model.nv, "direct Pinocchio calls below pass q as Pinocchio's q"

    # -- agreement on every quantity the timed code computes (full pose on a subset) ----
    worst = 0.0
    for q in Q[:500]:
        forward(model, ws, q)
        pose = frame_pose(model, ws, fid)
        Jp = position_jacobian(model, ws, q, fid)
        worst = max(worst,
                    _agree("analytic vs Pinocchio pose", schunk.fk(q, wrist="roll"), pose),
                    _agree("analytic vs Pinocchio J", schunk.jacobian(q), Jp[:, :4]),
                    _agree("Pinocchio J, column of q5", Jp[:, 4], np.zeros(3)))
        data = model.pin.createData()
        pin.framesForwardKinematics(model.pin, data, q)
        Jd = pin.computeFrameJacobian(model.pin, data, q, fid, LOCAL_WORLD_ALIGNED)
        worst = max(worst, _agree("direct vs wrapped Pinocchio J", Jd[:3], Jp),
                    _agree("direct vs wrapped Pinocchio pose", data.oMf[fid].homogeneous, pose))

    # -- single call -------------------------------------------------------------------
    q1 = Q[0].copy()
    q1_row = q1[None, :]
    data = model.pin.createData()

    def analytic_one() -> object:
        return schunk.fk(q1, wrist="roll"), schunk.jacobian(q1)

    def pin_wrapped_one() -> object:
        forward(model, ws, q1)
        return position_jacobian(model, ws, q1, fid)

    def pin_direct_one() -> object:
        pin.framesForwardKinematics(model.pin, data, q1)
        return pin.computeFrameJacobian(model.pin, data, q1, fid, LOCAL_WORLD_ALIGNED)

    def chain_one() -> object:
        R, p = chain.forward(q1_row)
        return (chain.points_from(R, p, joint, local_k),
                chain.jacobian_from(R, p, joint, local, model.nv))

    single = _single({
        "analytic fk+jacobian (5,)": analytic_one,
        "Pinocchio forward+position_jacobian": pin_wrapped_one,
        "Pinocchio direct fFK+computeFrameJacobian": pin_direct_one,
        "Chain forward+points+jacobian (1,5)": chain_one,
    })

    # -- vectorised over N -------------------------------------------------------------
    out: dict[str, tuple[np.ndarray, np.ndarray]] = {}

    def analytic_all() -> None:
        T = schunk.fk(Q, wrist="roll")
        out["analytic"] = T[:, :3, 3], schunk.jacobian(Q)

    def pin_loop() -> None:
        P = np.empty((N, 3))
        J = np.empty((N, 3, model.nv))
        oMf = ws.data.oMf
        for i in range(N):
            q = Q[i]
            forward(model, ws, q)
            P[i] = oMf[fid].translation
            J[i] = position_jacobian(model, ws, q, fid)
        out["pinocchio"] = P, J

    def chain_all() -> None:
        R, p = chain.forward(Q)           # one forward pass for both quantities
        out["chain"] = (chain.points_from(R, p, joint, local_k)[:, 0],
                        chain.jacobian_from(R, p, joint, local, model.nv))

    for fn in (analytic_all, chain_all):     # warm-up (the loop is warm from above)
        fn()
    vec = {"analytic fk+jacobian (N,5), 1 call": _total_s(analytic_all, REPEATS_NUMPY),
           "Chain forward+points+jacobian (N,5)": _total_s(chain_all, REPEATS_NUMPY),
           "Pinocchio loop forward+position_jacobian": _total_s(pin_loop, REPEATS_LOOP)}

    Pa, Ja = out["analytic"]
    Pp, Jp = out["pinocchio"]
    Pc, Jc = out["chain"]
    worst = max(worst, _agree("analytic vs Pinocchio position (N)", Pa, Pp),
                _agree("analytic vs Pinocchio J (N)", Ja, Jp[:, :, :4]),
                _agree("Pinocchio J column of q5 (N)", Jp[:, :, 4], np.zeros((N, 3))),
                _agree("Chain vs Pinocchio position (N)", Pc, Pp),
                _agree("Chain vs Pinocchio J (N)", Jc, Jp))

    # -- report ------------------------------------------------------------------------
    print(f"Schunk 5-DOF, frame 'tcp'; agreement: max abs difference {worst:.1e} (< {TOL:g})")
    print(f"\nsingle call, µs per call ({ROUNDS} blocks of {BLOCK} calls)")
    print(f"  {'method':44s} {'median':>8s} {'p10':>8s} {'p90':>8s}")
    med = {}
    for name, v in single.items():
        p10, p50, p90 = np.percentile(v, [10, 50, 90])
        med[name] = p50
        print(f"  {name:44s} {p50:8.2f} {p10:8.2f} {p90:8.2f}")
    a1, w1, d1, c1 = med.values()
    print(f"  time ratios: analytic / Pinocchio wrapped {a1 / w1:.1f}, "
          f"wrapped / direct {w1 / d1:.2f}, Chain / analytic {c1 / a1:.1f}")

    print(f"\nvectorised over N = {N:,} configurations (median of repeats)")
    print(f"  {'method':44s} {'total s':>8s} {'min s':>8s} {'config/s':>11s} {'µs/conf':>8s}")
    tot = {}
    for name, v in vec.items():
        t = float(np.median(v))
        tot[name] = t
        print(f"  {name:44s} {t:8.3f} {v.min():8.3f} {N / t:11.3g} {t / N * 1e6:8.3f}")
    ta, tc, tp = tot.values()
    print(f"  time ratios: Pinocchio loop / analytic {tp / ta:.1f}, Chain / Pinocchio loop "
          f"{tc / tp:.2f}, Chain / analytic {tc / ta:.1f}")
    print(f"  single call / vectorised, per configuration: analytic {a1 / (ta / N * 1e6):.0f}, "
          f"Chain {c1 / (tc / N * 1e6):.0f}; Pinocchio loop / its single call "
          f"{(tp / N * 1e6) / w1:.2f}")
