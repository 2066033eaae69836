"""The sphere model against exact collision checks of the URDF geometry (thesis §8.2).

The sphere model (:mod:`.spheres`) stands in for the collision geometry because sphere
distances are cheap, smooth and vectorise; this module measures what that costs and
checks that nothing is lost. For N configurations it compares the sphere model's verdict
(margin < 0: collision) with exact checks between the URDF collision primitives:

- exact checks use coal through Pinocchio (:class:`ExactGeometry`), whose pair loop runs
  in C++ (about 13 µs per configuration for the shipped arm's 41 pairs, so 10^5
  configurations take a few seconds in one process). Its GeometryModel holds exactly the
  geometry pairs between the *body pairs the sphere model checks*
  (:attr:`SphereModel.body_pairs`): neighbouring links, which always touch at their joint,
  and ignored pairs are excluded in both, so the two answer the same question. The judge's
  pass over all N configurations is one call into Pinocchio's batch check
  (``computeCollisionsInParallel``, ``threads`` of it; issue 21), pair by pair only for the
  ignored pairs and the missed configurations. Collision
  requests run with contacts enabled: Pinocchio's default (boolean-only GJK) reported
  some deeply penetrating pairs as free;
- **the guard's whole self-collision model** is judged (issue 12): it rejects a
  configuration when a sphere pair overlaps or an exact pair
  (:class:`~.rules.exact_pairs.ExactPairs`, checked on its geometry) is closer than its
  safety distance; the judge is coal on *every* body pair not joined by a joint
  (:func:`separable_pairs`) except the ``ignore``d pairs that intersect in every sample
  (those no configuration separates);
- **missed collisions**: the model says free while two judged geometries intersect.
  The worst one (deepest penetration, coal's signed distance; meshes report 0 once their
  surfaces cross) is kept. Zero is what the enclosure certificate (:mod:`.enclosure`) and
  the exact pairs' soundness guarantee; a sample is the empirical check;
- **false alarms**: the model rejects a configuration whose judged geometry is apart;
- **conservativeness**, on the first ``distance_samples`` configurations: coal's signed
  geometry distance against the sphere distance. The sphere model's margin includes the
  ``buffer`` (margin = |c_i - c_j| - r_i - r_j - buffer), so the like-for-like sphere
  distance is margin + buffer. With enclosure, geometry inside spheres gives
  geometry distance >= sphere distance whenever the spheres are apart; a configuration
  where the sphere distance is positive and exceeds the geometry distance is a violation.
  (For penetrating geometry the two depths are not ordered: both say "collision".);
- **cross-check** of coal against python-fcl on the first ``crosscheck_samples``
  configurations: the same primitives as ``fcl.Cylinder``/``fcl.Box``/``fcl.Sphere``,
  ``fcl.collide``, and ``fcl.distance`` with ``enable_signed_distance`` (without it
  python-fcl reports no penetration depth; it computes one for convex shapes only).
  Where fcl's distance exceeds coal's, coal's witness points are checked to lie on the two
  solids: a distance attained by two points of the shapes bounds the true one from above.
"""

from __future__ import annotations

import math
import time
from dataclasses import dataclass, field

import fcl
import numpy as np
import pinocchio as pin

from modelctl.kinematics.chain import Chain
from modelctl.model import RobotModel
from modelctl.safety.enclosure import closest_point
from modelctl.safety.geometry import Primitive, primitives
from modelctl.safety.rules.exact_pairs import ExactPairs
from modelctl.safety.spheres import SphereModel, body_names, neighbours

#: configurations with a signed geometry distance (conservativeness)
DISTANCE_SAMPLES = 5000
#: configurations checked with python-fcl as well
CROSSCHECK_SAMPLES = 300
#: configurations per call of the batch collision check
BATCH = 10_000
#: distances closer than this count as equal (m): coal's GJK/EPA tolerance is 1e-6
AGREE = 1e-5
#: a witness point must lie this close to its solid (m)
WITNESS = 1e-6


def separable_pairs(model: RobotModel) -> tuple[tuple[str, str], ...]:
    """Every pair of bodies that carry collision geometry and are not joined by a joint."""
    bodies = body_names(model)
    joints = sorted({int(o.parentJoint) for o in model.geometry.geometryObjects})
    return tuple((bodies[a], bodies[b]) for i, a in enumerate(joints) for b in joints[i + 1:]
                 if not neighbours(model, a, b))


class ExactGeometry:
    """coal (through Pinocchio) on the geometry pairs of the sphere model's body pairs, or
    of the given ``body_pairs`` (names of :func:`body_names`)."""

    def __init__(self, model: RobotModel, spheres: SphereModel | None = None,
                 body_pairs: tuple[tuple[str, str], ...] | None = None) -> None:
        bodies = body_names(model)
        chosen = body_pairs if body_pairs is not None else (
            spheres.body_pairs if spheres is not None else ())
        wanted = {frozenset(p) for p in chosen}
        self.model = model
        self.geometry = model.geometry.copy()
        self.geometry.removeAllCollisionPairs()
        objs = self.geometry.geometryObjects
        names, codes, pairs = [], [], []
        for a in range(len(objs)):
            for b in range(a + 1, len(objs)):
                ba, bb = bodies[objs[a].parentJoint], bodies[objs[b].parentJoint]
                if frozenset((ba, bb)) in wanted and ba != bb:
                    self.geometry.addCollisionPair(pin.CollisionPair(a, b))
                    names.append(f"{objs[a].name} ~ {objs[b].name}")
                    codes.append(f"{ba}-{bb}")
                    pairs.append((a, b))
        self.pair_names: tuple[str, ...] = tuple(names)
        self.pair_codes: tuple[str, ...] = tuple(codes)
        self.pairs: tuple[tuple[int, int], ...] = tuple(pairs)
        self.data = model.pin.createData()
        self.geometry_data = pin.GeometryData(self.geometry)
        for request in self.geometry_data.collisionRequests:
            # Pinocchio's default (no contact) takes coal's boolean-only GJK path, which
            # measured ~1 false "free" per 10^5 pair checks here, some 9 cm deep; with
            # contacts, verdicts match coal's signed distances on 1.2e6 pair checks
            request.enable_contact = True
        self._q = pin.neutral(model.pin)
        self._pool: pin.GeometryPool | None = None
        self._pool_threads = 0

    @property
    def size(self) -> int:
        return len(self.pairs)

    def collides(self, Q: np.ndarray) -> np.ndarray:
        """Whether any checked geometry pair intersects, per configuration (N,)."""
        out = np.empty(Q.shape[0], dtype=bool)
        m, d, g, gd, qp = self.model, self.data, self.geometry, self.geometry_data, self._q
        for n, q in enumerate(Q):
            out[n] = pin.computeCollisions(m.pin, d, g, gd, m.to_pinocchio(q, qp), False)
        return out

    def collides_batch(self, Q: np.ndarray, threads: int = 1) -> np.ndarray:
        """:meth:`collides` in one call into Pinocchio's batch (a pool of ``threads``
        geometry data, contacts enabled as here; the configurations' loop in C++)."""
        if not self.size:
            return np.zeros(Q.shape[0], dtype=bool)
        if self._pool is None or self._pool_threads != threads:
            self._pool = pin.GeometryPool(self.model.pin, self.geometry, threads)
            for gd in self._pool.getGeometryDatas():
                for request in gd.collisionRequests:
                    request.enable_contact = True
            self._pool_threads = threads
        out = np.empty(Q.shape[0], dtype=bool)
        for start in range(0, Q.shape[0], BATCH):
            chunk = Q[start:start + BATCH]
            qs = np.empty((self.model.pin.nq, chunk.shape[0]))
            for n, q in enumerate(chunk):
                qs[:, n] = self.model.to_pinocchio(q, self._q)
            out[start:start + chunk.shape[0]] = np.asarray(
                pin.computeCollisionsInParallel(threads, self._pool, qs, False, False),
                dtype=bool)
        return out

    def pair_collisions(self, Q: np.ndarray) -> np.ndarray:
        """Whether each checked pair intersects, per configuration (N, P)."""
        out = np.empty((Q.shape[0], self.size), dtype=bool)
        m, d, g, gd, qp = self.model, self.data, self.geometry, self.geometry_data, self._q
        for n, q in enumerate(Q):
            pin.computeCollisions(m.pin, d, g, gd, m.to_pinocchio(q, qp), False)
            out[n] = [r.isCollision() for r in gd.collisionResults]
        return out

    def distances(self, Q: np.ndarray) -> np.ndarray:
        """Signed distance (N, P) of every checked pair (m; negative: penetration depth)."""
        out = np.empty((Q.shape[0], self.size))
        m, d, g, gd, qp = self.model, self.data, self.geometry, self.geometry_data, self._q
        for n, q in enumerate(Q):
            pin.computeDistances(m.pin, d, g, gd, m.to_pinocchio(q, qp))
            out[n] = [r.min_distance for r in gd.distanceResults]
        return out

    def witnesses(self, q: np.ndarray) -> list[tuple[np.ndarray, np.ndarray]]:
        """coal's nearest points (world, m) of every pair at ``q`` (after a distance query)."""
        pin.computeDistances(self.model.pin, self.data, self.geometry, self.geometry_data,
                             self.model.to_pinocchio(q, self._q))
        return [(np.array(r.getNearestPoint1()), np.array(r.getNearestPoint2()))
                for r in self.geometry_data.distanceResults]


# -- python-fcl, the independent check -------------------------------------------------------
def fcl_shape(prim: Primitive) -> fcl.CollisionGeometry:
    if prim.kind == "cylinder":
        return fcl.Cylinder(prim.size[0], 2.0 * prim.size[1])
    if prim.kind == "box":
        return fcl.Box(*(2.0 * np.array(prim.size)))
    return fcl.Sphere(prim.size[0])


def placement(prim: Primitive, R: np.ndarray, p: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """World rotation and origin of ``prim`` from its joint's placement (R, p)."""
    return R @ prim.rotation, p + R @ prim.translation


class FclGeometry:
    """The same pairs as an :class:`ExactGeometry`, with python-fcl on the primitives."""

    def __init__(self, model: RobotModel, exact: ExactGeometry) -> None:
        prims = {p.index: p for p in primitives(model)}
        self.pairs = tuple(k for k, (a, b) in enumerate(exact.pairs)
                           if a in prims and b in prims)
        used = sorted({g for k in self.pairs for g in exact.pairs[k]})
        self.prims = {g: prims[g] for g in used}
        self.objects = {g: fcl.CollisionObject(fcl_shape(p), fcl.Transform())
                        for g, p in self.prims.items()}
        self.geometry_pairs = tuple(exact.pairs[k] for k in self.pairs)
        self.collision_request = fcl.CollisionRequest()
        self.distance_request = fcl.DistanceRequest(enable_signed_distance=True)

    def place(self, R: np.ndarray, p: np.ndarray) -> None:
        """Move every object to the joint placements R (nj, 3, 3), p (nj, 3)."""
        for g, prim in self.prims.items():
            Rw, tw = placement(prim, R[prim.joint], p[prim.joint])
            self.objects[g].setTransform(fcl.Transform(Rw, tw))

    def evaluate(self) -> tuple[np.ndarray, np.ndarray]:
        """(collides (P,), signed distance (P,)) of the pairs at the current placement."""
        hit = np.empty(len(self.pairs), dtype=bool)
        dist = np.empty(len(self.pairs))
        for k, (a, b) in enumerate(self.geometry_pairs):
            result = fcl.CollisionResult()
            fcl.collide(self.objects[a], self.objects[b], self.collision_request, result)
            hit[k] = result.is_collision
            dist[k] = fcl.distance(self.objects[a], self.objects[b], self.distance_request,
                                   fcl.DistanceResult())
        return hit, dist


# -- results ---------------------------------------------------------------------------------
def _stats(x: np.ndarray) -> dict[str, float | None]:
    if x.size == 0:
        return {"min": None, "median": None, "max": None}
    return {"min": float(x.min()), "median": float(np.median(x)), "max": float(x.max())}


@dataclass(frozen=True)
class WorstMiss:
    """The missed collision with the deepest geometry penetration."""

    q: tuple[float, ...]           # rad or m, per joint
    depth: float                   # penetration depth (m, > 0)
    pair: str                      # "link/name ~ link/name"
    sphere_margin: float           # the sphere model's margin there (m, >= 0)

    def as_dict(self) -> dict[str, object]:
        return {"q": list(self.q), "depth_m": self.depth, "pair": self.pair,
                "sphere_margin_m": self.sphere_margin}


@dataclass(frozen=True)
class Conservativeness:
    """Signed geometry distance against the sphere distance (margin + buffer)."""

    configurations: int
    buffer: float
    apart: int                     # configurations whose geometry is apart
    #: geometry distance - sphere distance over the configurations whose geometry is apart
    gap: dict[str, float | None]
    #: configurations whose sphere distance is positive and exceeds the geometry distance
    violations: int
    #: pair checks where coal's collision verdict contradicts its own signed distance
    #: (|distance| > AGREE), over the same configurations
    coal_contradictions: int = 0

    def as_dict(self) -> dict[str, object]:
        return {"configurations": self.configurations, "buffer_m": self.buffer,
                "sphere_distance": "sphere margin + buffer",
                "geometry_apart": self.apart, "gap_m": self.gap,
                "violations": self.violations,
                "coal_verdict_contradicts_distance": self.coal_contradictions}


@dataclass(frozen=True)
class CrossCheck:
    """coal against python-fcl on the same pairs and placements."""

    configurations: int
    pair_checks: int
    collision_disagreements: int
    #: max |fcl - coal| of the signed distance where both report a collision (m)
    penetration_max_diff: float | None
    #: |fcl - coal| of the distance of separated pairs (m)
    separation_diff: dict[str, float | None]
    #: per configuration, |fcl - coal| of the smallest signed distance (m)
    min_distance_diff: dict[str, float | None]
    #: pair checks where fcl reports a smaller distance than coal (beyond AGREE)
    fcl_closer: int
    #: pair checks where fcl reports a larger distance than coal, and how many of those
    #: coal backs with witness points on both solids (so fcl's value is not the minimum)
    fcl_farther: int
    coal_witnessed: int

    @property
    def consistent(self) -> bool:
        """Same collision verdicts and depths; fcl never closer; its larger distances refuted.

        python-fcl's GJK (libccd) overestimates some separation distances between smooth
        shapes; each such case counts as resolved when coal's witness points, on the two
        solids, are closer than fcl's distance.
        """
        return (self.collision_disagreements == 0 and self.fcl_closer == 0
                and self.coal_witnessed == self.fcl_farther
                and (self.penetration_max_diff is None or self.penetration_max_diff <= AGREE))

    def as_dict(self) -> dict[str, object]:
        return {"configurations": self.configurations, "pair_checks": self.pair_checks,
                "consistent": self.consistent,
                "collision_disagreements": self.collision_disagreements,
                "penetration_max_diff_m": self.penetration_max_diff,
                "separation_diff_m": self.separation_diff,
                "min_distance_diff_m": self.min_distance_diff,
                "fcl_closer": self.fcl_closer, "fcl_farther": self.fcl_farther,
                "coal_witnessed": self.coal_witnessed}


@dataclass(frozen=True)
class Verification:
    """The sampled comparison of the sphere model with the exact geometry."""

    samples: int
    checked_pairs: int             # geometry pairs checked exactly
    body_pairs: tuple[str, ...]
    geometry_collisions: int
    sphere_rejections: int
    missed: int
    missed_by_pair: dict[str, int]  # body pair of the deepest penetration -> count
    worst: WorstMiss | None
    false_alarms: int
    conservativeness: Conservativeness
    crosscheck: CrossCheck
    timings: dict[str, float] = field(default_factory=dict)
    #: sphere pairs the guard checks, and before the proven-far ones were left out
    sphere_pairs: int = 0
    candidate_pairs: int = 0
    #: samples where the pruned and the full sphere model disagree (a proven-far pair
    #: overlapping would show here; the proof says 0)
    pruning_disagreements: int = 0
    #: the body pairs judged for missed collisions and false alarms: every separable pair
    #: (not joined by a joint) but the ignored ones in collision in every sample
    judged_pairs: tuple[str, ...] = ()
    #: ignored body pairs in collision in every sample (not judged)
    always_ignored: tuple[str, ...] = ()
    #: the exact pairs (checked on their geometry by the guard) and their rejections
    exact_pairs: tuple[str, ...] = ()
    exact_rejections: int = 0

    @property
    def false_alarm_rate(self) -> float:
        return self.false_alarms / self.samples

    def as_dict(self) -> dict[str, object]:
        free = self.samples - self.geometry_collisions
        return {"samples": self.samples, "checked_geometry_pairs": self.checked_pairs,
                "body_pairs": list(self.body_pairs),
                "judged_body_pairs": list(self.judged_pairs),
                "ignored_always_in_collision": list(self.always_ignored),
                "exact_pairs": list(self.exact_pairs),
                "geometry_collisions": self.geometry_collisions,
                "sphere_rejections": self.sphere_rejections,
                "exact_rejections": self.exact_rejections,
                "missed_collisions": self.missed, "missed_by_pair": self.missed_by_pair,
                "worst_missed": self.worst.as_dict() if self.worst else None,
                "false_alarms": self.false_alarms, "false_alarm_rate": self.false_alarm_rate,
                "false_alarms_of_free": self.false_alarms / free if free else None,
                "conservativeness": self.conservativeness.as_dict(),
                "crosscheck": self.crosscheck.as_dict(), "timings_s": self.timings,
                "sphere_pairs": self.sphere_pairs, "candidate_pairs": self.candidate_pairs,
                "pruning_disagreements": self.pruning_disagreements}


# -- the comparison --------------------------------------------------------------------------
def _on_solid(prim: Primitive, R: np.ndarray, t: np.ndarray, x: np.ndarray,
              tol: float) -> bool:
    local = ((x - t) @ R)[None, :]
    return float(np.linalg.norm(closest_point(prim, local) - local)) <= tol


def crosscheck(model: RobotModel, exact: ExactGeometry, Q: np.ndarray, R: np.ndarray,
               p: np.ndarray) -> CrossCheck:
    """coal against python-fcl at configurations ``Q`` with joint placements ``R``, ``p``."""
    other = FclGeometry(model, exact)
    sel = np.array(other.pairs, dtype=int)
    if not sel.size:                 # no primitive pairs (meshes only): nothing to compare
        return CrossCheck(configurations=int(Q.shape[0]), pair_checks=0,
                          collision_disagreements=0, penetration_max_diff=None,
                          separation_diff=_stats(np.zeros(0)),
                          min_distance_diff=_stats(np.zeros(0)), fcl_closer=0,
                          fcl_farther=0, coal_witnessed=0)
    coal_d = exact.distances(Q)[:, sel]
    coal_hit = exact.pair_collisions(Q)[:, sel]
    fcl_hit = np.empty_like(coal_d, dtype=bool)
    fcl_d = np.empty_like(coal_d)
    for n in range(Q.shape[0]):
        other.place(R[n], p[n])
        fcl_hit[n], fcl_d[n] = other.evaluate()
    both = coal_hit & fcl_hit
    apart = ~coal_hit & ~fcl_hit
    diff = fcl_d - coal_d
    farther = apart & (diff > AGREE)
    witnessed = 0
    prims = other.prims
    for n, k in zip(*np.nonzero(farther), strict=True):
        p1, p2 = exact.witnesses(Q[n])[int(sel[k])]
        a, b = other.geometry_pairs[k]
        ra, ta = placement(prims[a], R[n, prims[a].joint], p[n, prims[a].joint])
        rb, tb = placement(prims[b], R[n, prims[b].joint], p[n, prims[b].joint])
        if (_on_solid(prims[a], ra, ta, p1, WITNESS) and _on_solid(prims[b], rb, tb, p2, WITNESS)
                and float(np.linalg.norm(p1 - p2)) + 2.0 * WITNESS < fcl_d[n, k]):
            witnessed += 1
    return CrossCheck(
        configurations=int(Q.shape[0]), pair_checks=int(coal_d.size),
        collision_disagreements=int(np.count_nonzero(coal_hit != fcl_hit)),
        penetration_max_diff=float(np.abs(diff[both]).max()) if both.any() else None,
        separation_diff=_stats(np.abs(diff[apart])),
        min_distance_diff=(_stats(np.abs(fcl_d.min(axis=1) - coal_d.min(axis=1)))
                           if sel.size else _stats(np.zeros(0))),
        fcl_closer=int(np.count_nonzero(apart & (diff < -AGREE))),
        fcl_farther=int(np.count_nonzero(farther)), coal_witnessed=witnessed)


def verify(model: RobotModel, spheres: SphereModel, Q: np.ndarray,
           distance_samples: int = DISTANCE_SAMPLES,
           crosscheck_samples: int = CROSSCHECK_SAMPLES, exact_pairs: ExactPairs | None = None,
           ignore: tuple[tuple[str, str], ...] = (), threads: int = 1) -> Verification:
    """Compare the guard's self-collision model with exact geometry checks at ``Q`` (N, nv).

    The model rejects a configuration when a sphere pair overlaps or an exact pair
    (``exact_pairs``, the guard's rule) is closer than its safety distance. It is judged
    against coal on every separable body pair except the ``ignore``d ones that collide in
    every sample: a missed collision is a configuration the model accepts while one of
    those pairs intersects, a false alarm one it rejects while all of them are apart.
    ``threads``: coal's collision checks of the judge run on this many threads.
    """
    Q = np.atleast_2d(np.asarray(Q, dtype=float))
    timings: dict[str, float] = {}
    t0 = time.perf_counter()
    chain = Chain.from_model(model)
    margin, _ = spheres.batch_min(chain, Q, pairs=False)
    timings["spheres"] = time.perf_counter() - t0
    full = spheres.unpruned()
    full_margin = margin if full is spheres else full.batch_min(chain, Q, pairs=False)[0]
    t0 = time.perf_counter()
    exact_margin = (exact_pairs.batch_margin(Q) if exact_pairs is not None
                    else np.full(Q.shape[0], np.inf))
    timings["exact_pairs"] = time.perf_counter() - t0

    t0 = time.perf_counter()
    exact = ExactGeometry(model, spheres)
    everything = separable_pairs(model)
    judge_all = ExactGeometry(model, body_pairs=everything)
    skipped = {f"{a}-{b}" for a, b in ignore} | {f"{b}-{a}" for a, b in ignore}
    # the ignored pairs pair by pair (those in collision in every sample are not judged),
    # then every other judged pair in one batch: collides or not, per configuration
    ignored = tuple(p for p in everything if f"{p[0]}-{p[1]}" in skipped)
    always: tuple[str, ...] = ()
    if ignored:
        judge_ignored = ExactGeometry(model, body_pairs=ignored)
        flags = judge_ignored.pair_collisions(Q)
        codes = np.array(judge_ignored.pair_codes)
        always = tuple(c for c in dict.fromkeys(judge_ignored.pair_codes)
                       if flags[:, codes == c].any(axis=1).all())
    judged = tuple(p for p in everything if f"{p[0]}-{p[1]}" not in always)
    keep = np.array([c not in always for c in judge_all.pair_codes], dtype=bool)
    hit = ExactGeometry(model, body_pairs=judged).collides_batch(Q, threads)
    timings["coal_collisions"] = time.perf_counter() - t0

    sphere_rejected = margin < 0.0
    exact_rejected = exact_margin < 0.0
    rejected = sphere_rejected | exact_rejected
    missed_idx = np.flatnonzero(~rejected & hit)
    worst: WorstMiss | None = None
    by_pair: dict[str, int] = {}
    if missed_idx.size:
        # depth of each intersecting judged pair (coal's signed distance; the surfaces of
        # two meshes report 0 once they intersect): the deepest one counts
        d = judge_all.distances(Q[missed_idx])
        flags = judge_all.pair_collisions(Q[missed_idx])
        depth = np.where(flags & keep, np.maximum(-d, 0.0), -1.0)
        deepest = np.argmax(depth, axis=1)
        for k in deepest:
            code = judge_all.pair_codes[int(k)]
            by_pair[code] = by_pair.get(code, 0) + 1
        i = int(np.argmax(depth[np.arange(depth.shape[0]), deepest]))
        n, k = int(missed_idx[i]), int(deepest[i])
        worst = WorstMiss(tuple(float(v) for v in Q[n]), float(depth[i, k]),
                          judge_all.pair_names[k], float(min(margin[n], exact_margin[n])))

    t0 = time.perf_counter()
    m = min(distance_samples, Q.shape[0])
    pair_d = exact.distances(Q[:m])
    pair_hit = exact.pair_collisions(Q[:m])
    contradictions = int(np.count_nonzero((pair_hit != (pair_d < 0.0))
                                          & (np.abs(pair_d) > AGREE)))
    geo = pair_d.min(axis=1) if exact.size else np.full(m, math.inf)
    sph = full_margin[:m] + spheres.buffer     # pair by pair: the full model's distance
    apart = geo > 0.0
    cons = Conservativeness(
        configurations=m, buffer=spheres.buffer, apart=int(np.count_nonzero(apart)),
        gap=_stats(geo[apart] - sph[apart]),
        violations=int(np.count_nonzero((sph > 0.0) & (sph > geo + AGREE))),
        coal_contradictions=contradictions)
    timings["coal_distances"] = time.perf_counter() - t0

    t0 = time.perf_counter()
    c = min(crosscheck_samples, Q.shape[0])
    R, p = chain.forward(Q[:c])
    cross = crosscheck(model, exact, Q[:c], R, p)
    timings["fcl_crosscheck"] = time.perf_counter() - t0
    return Verification(
        samples=int(Q.shape[0]), checked_pairs=exact.size,
        body_pairs=tuple(f"{a}-{b}" for a, b in spheres.body_pairs),
        geometry_collisions=int(np.count_nonzero(hit)),
        sphere_rejections=int(np.count_nonzero(sphere_rejected)), missed=int(missed_idx.size),
        missed_by_pair=by_pair, worst=worst,
        false_alarms=int(np.count_nonzero(rejected & ~hit)), conservativeness=cons,
        crosscheck=cross, timings=timings, sphere_pairs=len(spheres.pair_i),
        candidate_pairs=spheres.candidate_pairs,
        pruning_disagreements=int(np.count_nonzero((margin < 0.0) != (full_margin < 0.0))),
        judged_pairs=tuple(dict.fromkeys(c for c, k in zip(judge_all.pair_codes, keep,
                                                               strict=True) if k)),
        always_ignored=always,
        exact_pairs=(tuple(f"{a}-{b}" for a, b in exact_pairs.body_pairs)
                     if exact_pairs is not None else ()),
        exact_rejections=int(np.count_nonzero(exact_rejected)))
