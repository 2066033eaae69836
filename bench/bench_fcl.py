"""Exact geometry checks: per-call cost of coal and python-fcl, verify-spheres throughput.

Shipped ``schunk_5dof.urdf`` and its sphere model. Calls are timed over a fixed set of
``NQ`` configurations from ``model.sample(default_rng(0), NQ)`` (about 38 % of them in
self-collision, so both separated and penetrating queries are in the mix); a timed block
runs through all of them once and the per-call figure is block time / ``NQ`` (median,
p10, p90 over ``ROUNDS`` blocks, methods interleaved block by block):

* coal via Pinocchio, all checked pairs of one configuration (the 41 geometry pairs of
  the sphere model's link pairs): ``pin.computeDistances`` and ``pin.computeCollisions``
  (with contacts enabled, as :class:`~modelctl.safety.verify.ExactGeometry` runs it),
  forward kinematics and placement update included;
* one pair (cylinder-cylinder ``base_link/j1_module ~ link2/link2_tube`` and
  cylinder-box ``base_link/j1_module ~ link5/gripper_body``) with world transforms computed
  beforehand: ``coal.distance`` (signed) and ``fcl.distance`` with
  ``enable_signed_distance`` (its two ``setTransform`` calls included), ``fcl.collide``;
* ``verify`` on N = 1e5 configurations (the work of ``modelctl verify-spheres`` after the
  enclosure certificate) and the enclosure certificate itself.

Before timing, coal and fcl are checked to give the same collision verdicts on the pairs.
Run: ``python -m bench fcl``.
"""

from __future__ import annotations

import time
from collections.abc import Callable

import coal
import fcl
import numpy as np
import pinocchio as pin

from modelctl.config import load_config
from modelctl.kinematics.chain import Chain
from modelctl.model import RobotModel
from modelctl.resources import ARM_URDF, shipped_urdf
from modelctl.safety.enclosure import check_enclosure
from modelctl.safety.geometry import primitives
from modelctl.safety.spheres import SphereModel
from modelctl.safety.verify import ExactGeometry, fcl_shape, placement, verify

NQ = 200             # configurations per timed block
ROUNDS = 25          # timed blocks per method
N = 100_000          # configurations of the throughput run
REPEATS = 3          # repeats of the throughput run
PAIRS = ("base_link/j1_module ~ link2/link2_tube", "base_link/j1_module ~ link5/gripper_body")

Call = Callable[[], object]


def _interleaved(methods: dict[str, Call]) -> dict[str, np.ndarray]:
    """Per-call µs of each method (a call = one pass over NQ configurations / NQ)."""
    for fn in methods.values():
        fn()
    out: dict[str, list[float]] = {name: [] for name in methods}
    for _ in range(ROUNDS):
        for name, fn in methods.items():
            t0 = time.perf_counter_ns()
            fn()
            out[name].append((time.perf_counter_ns() - t0) / NQ / 1e3)
    return {name: np.array(v) for name, v in out.items()}


def _row(name: str, us: np.ndarray) -> str:
    p10, med, p90 = np.percentile(us, [10, 50, 90])
    return f"| {name} | {med:.2f} | {p10:.2f} | {p90:.2f} |"


def main() -> None:
    urdf = shipped_urdf(ARM_URDF)
    model = RobotModel.from_urdf(urdf)
    cfg = load_config(urdf, required=True)
    spheres = SphereModel.from_settings(model, cfg.safety.self_collision, cfg.path)
    exact = ExactGeometry(model, spheres)
    Q = model.sample(np.random.default_rng(0), NQ)
    R, p = Chain.from_model(model).forward(Q)
    hit = exact.pair_collisions(Q)
    print(f"{NQ} configurations, {exact.size} checked geometry pairs, "
          f"{hit.any(axis=1).mean():.0%} of the configurations in collision")

    pm, data, gm, gd = model.pin, exact.data, exact.geometry, exact.geometry_data
    prims = {pr.index: pr for pr in primitives(model)}

    def all_distances() -> None:
        for q in Q:
            pin.computeDistances(pm, data, gm, gd, q)

    def all_collisions() -> None:
        for q in Q:
            pin.computeCollisions(pm, data, gm, gd, q, False)

    methods: dict[str, Call] = {
        f"coal via Pinocchio, computeDistances, {exact.size} pairs": all_distances,
        f"coal via Pinocchio, computeCollisions, {exact.size} pairs": all_collisions,
    }
    for label in PAIRS:
        k = exact.pair_names.index(label)
        a, b = (prims[g] for g in exact.pairs[k])
        placements = [(placement(a, R[n, a.joint], p[n, a.joint]),
                       placement(b, R[n, b.joint], p[n, b.joint])) for n in range(NQ)]
        coal_tf = [(coal.Transform3s(ra, ta), coal.Transform3s(rb, tb))
                   for (ra, ta), (rb, tb) in placements]
        fcl_tf = [(fcl.Transform(ra, ta), fcl.Transform(rb, tb))
                  for (ra, ta), (rb, tb) in placements]
        ga, gb = gm.geometryObjects[a.index].geometry, gm.geometryObjects[b.index].geometry
        oa, ob = fcl.CollisionObject(fcl_shape(a)), fcl.CollisionObject(fcl_shape(b))
        dreq, creq = fcl.DistanceRequest(enable_signed_distance=True), fcl.CollisionRequest()
        coal_req = coal.DistanceRequest()
        for n, (ta, tb) in enumerate(fcl_tf):       # same verdicts before timing
            oa.setTransform(ta)
            ob.setTransform(tb)
            res = fcl.CollisionResult()
            fcl.collide(oa, ob, creq, res)
            assert res.is_collision == hit[n, k], f"{label}: coal and fcl disagree at {n}"

        def coal_one(ga=ga, gb=gb, tfs=coal_tf, req=coal_req) -> None:
            for ta, tb in tfs:
                coal.distance(ga, ta, gb, tb, req, coal.DistanceResult())

        def fcl_one(oa=oa, ob=ob, tfs=fcl_tf, req=dreq) -> None:
            for ta, tb in tfs:
                oa.setTransform(ta)
                ob.setTransform(tb)
                fcl.distance(oa, ob, req, fcl.DistanceResult())

        def fcl_collide(oa=oa, ob=ob, tfs=fcl_tf, req=creq) -> None:
            for ta, tb in tfs:
                oa.setTransform(ta)
                ob.setTransform(tb)
                fcl.collide(oa, ob, req, fcl.CollisionResult())

        kinds = f"{a.kind}-{b.kind}"
        methods[f"coal.distance, one {kinds} pair"] = coal_one
        methods[f"fcl.distance (signed), one {kinds} pair"] = fcl_one
        methods[f"fcl.collide, one {kinds} pair"] = fcl_collide

    us = _interleaved(methods)
    print("\n| call | median µs | p10 µs | p90 µs |\n|---|---:|---:|---:|")
    for name, v in us.items():
        print(_row(name, v))

    t0 = time.perf_counter()
    enclosure = check_enclosure(model, spheres)
    t_enclosure = time.perf_counter() - t0
    assert all(e.ok for e in enclosure)
    Qn = model.sample(np.random.default_rng(0), N)
    totals, parts = [], []
    for _ in range(REPEATS):
        t0 = time.perf_counter()
        v = verify(model, spheres, Qn)
        totals.append(time.perf_counter() - t0)
        parts.append(v.timings)
    assert v.missed == 0
    best = int(np.argsort(totals)[len(totals) // 2])
    total = totals[best]
    print(f"\nverify on N = {N}: {total:.2f} s (median of {REPEATS}), {N / total:.3g} "
          f"configurations/s, one process; parts: "
          + ", ".join(f"{k} {s:.2f} s" for k, s in parts[best].items()))
    print(f"enclosure certificate: {t_enclosure:.2f} s for {len(enclosure)} geometries, "
          f"{sum(e.cubes for e in enclosure)} cubes")
