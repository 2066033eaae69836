"""The exact collision geometry the monitor judges with: coal through Pinocchio.

Three categories of pairs share one forward kinematics per configuration, each a Pinocchio
``GeometryModel`` of the URDF's collision objects (named ``link/name``, see
:mod:`modelctl.model`) plus, where needed, the environment:

- **table**: a coal ``Halfspace`` ``z <= height`` in the base frame (the table top of the
  ``[table]`` section) against every collision object on a moving link. Objects fixed to
  the base (the base module standing on the table) are not checked: they cannot move;
- **obstacles**: each :class:`modelctl.scene.obstacle.Box` as a coal ``Box`` at its pose,
  against every collision object on a moving link;
- **self**: every pair of collision objects whose links are not neighbours. Two objects are
  on neighbouring links when one's parent joint (Pinocchio's ``parentJoint``, the joint
  that moves it) is the other's parent in the kinematic tree (``model.parents``), i.e. the
  two links are joined by one joint and touch there by construction; objects moved by the
  same joint are one rigid body and never checked. This is decided here from the Pinocchio
  model alone, independently of the guard's sphere model and its body pairs.

Distances are coal's signed distances (negative: penetration depth), one
``pinocchio.computeDistance`` per pair. Distance queries are used, not collision queries:
Pinocchio's default collision requests take coal's boolean-only path, which the project
measured to miss about 1 in 10^5 penetrating pairs; the signed distance is the quantity the
monitor reports anyway.

**Which pairs are passed to coal** (:meth:`CollisionScene.evaluate`, ``cull=True``): the
category minimum is exact without evaluating every pair. Each pair ``p`` has a rate
``r_p`` (:func:`pair_rates`, the reach bound of :mod:`.sweep`): from configuration ``q0`` to
``q`` its distance changes by at most ``r_p . |q - q0|``. The scene keeps, per pair, a
lower bound on its distance at the configuration of the last evaluation (coal's value for a
pair evaluated there) and lowers it by ``r_p . |dq|`` at the next one. Per category the
pair that was closest is evaluated first; its distance ``d`` bounds the new minimum from
above, so only the pairs whose lower bound is below ``d`` plus a margin for coal's
accuracy (:data:`CULL_SLACK`, :data:`COAL_RELATIVE`) can be closer and go to coal; every
other pair is provably farther, so the minimum over the evaluated pairs is the minimum
over all of them (coal's value, of coal's closest pair). A category whose minimum is at or
below zero (contact) gets every pair evaluated, so a reported penetration never rests on a
bound, and a pair in contact keeps no lower bound (coal's penetration depth comes from EPA
and is an estimate: only its sign is used). The first evaluation, and one after a jump
that leaves most pairs in doubt, evaluates every pair in coal's own loop.
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass

import coal
import numpy as np
import pinocchio as pin

from modelctl.model import RobotModel
from modelctl.scene.obstacle import Box

#: margins for coal's accuracy: with its default tolerance GJK returns a separation up to
#: 2e-6 m above the converged one (measured on this arm, 1e5 pairs against a 1e-12
#: tolerance: never below it) and depends on the pair's previous call (its warm start). A
#: pair is skipped only when its lower bound exceeds the distance ``d`` of its category's
#: first pair by ``CULL_SLACK + COAL_RELATIVE * |d|`` (m): ten times that error
CULL_SLACK = 2e-5
COAL_RELATIVE = 1e-4

#: above this share of the pairs as candidates, every pair is evaluated in coal's own loop
FULL_SHARE = 0.6

#: category names in the order of :attr:`CollisionScene.minima`
CATEGORIES = ("table", "obstacle", "self")


@dataclass(frozen=True)
class _Scene:
    """One category of pairs: its geometry, the names of its pairs and their offset in the
    scene's per-pair arrays."""

    geometry: pin.GeometryModel
    data: pin.GeometryData
    #: per collision pair: "link/name ~ link/name", "link/name ~ table", ...
    names: tuple[str, ...]
    #: index of the first pair in :attr:`CollisionScene.lower` and friends
    start: int

    @property
    def empty(self) -> bool:
        return not self.names


def non_neighbour_pairs(model: RobotModel) -> list[tuple[int, int]]:
    """Index pairs (a, b), a < b, of the URDF collision objects on links that are not
    neighbours (see the module docstring)."""
    objs = model.geometry.geometryObjects
    parents = model.pin.parents
    out = []
    for a in range(len(objs)):
        ja = objs[a].parentJoint
        for b in range(a + 1, len(objs)):
            jb = objs[b].parentJoint
            if ja == jb or parents[ja] == jb or parents[jb] == ja:
                continue
            out.append((a, b))
    return out


def moving_objects(model: RobotModel) -> list[int]:
    """Indices of the collision objects on links a joint moves (not fixed to the base)."""
    return [k for k, o in enumerate(model.geometry.geometryObjects) if o.parentJoint != 0]


def bounding_radius(shape: object) -> float:
    """Radius about the shape's own origin that contains all of it (m)."""
    if isinstance(shape, coal.Cylinder):
        return math.hypot(shape.radius, shape.halfLength)
    if isinstance(shape, coal.Box):
        return float(np.linalg.norm(shape.halfSide))
    if isinstance(shape, coal.Sphere):
        return float(shape.radius)
    if isinstance(shape, coal.Capsule):
        return float(shape.radius + shape.halfLength)
    shape.computeLocalAABB()  # type: ignore[attr-defined]
    return float(np.linalg.norm(shape.aabb_center) + shape.aabb_radius)  # type: ignore[attr-defined]


def _prismatic(shortname: str) -> bool:
    return "Prismatic" in shortname or shortname in ("JointModelPX", "JointModelPY",
                                                     "JointModelPZ")


def reach_matrix(model: RobotModel) -> np.ndarray:
    """``R`` (objects × nv): travel of each collision object per unit motion of each joint
    (m/rad, or 1 for a prismatic joint); 0 where the joint does not move the object.

    For object ``o`` and joint ``j`` that moves it, every point of ``o`` lies within
    ``R[o, j]`` of the joint's origin in every configuration: the lengths of the joint
    placements from ``j`` to ``o``'s joint + the object's offset in its joint frame + its
    bounding radius. A revolute joint turning by ``dq`` moves the point by at most
    ``R[o, j] |dq|``, a prismatic one by ``|dq|``."""
    pm = model.pin
    objs = model.geometry.geometryObjects
    out = np.zeros((len(objs), model.nv))
    for o, obj in enumerate(objs):
        tail = float(np.linalg.norm(obj.placement.translation)) + bounding_radius(obj.geometry)
        j = obj.parentJoint
        while j > 0:
            jm = pm.joints[j]
            if jm.nv != 1:
                raise ValueError(f"joint '{pm.names[j]}' has {jm.nv} degrees of freedom")
            name = jm.shortname()
            if _prismatic(name):
                out[o, jm.idx_v] = 1.0
            elif "Helical" in name:
                raise ValueError(f"joint '{pm.names[j]}' is helical: no motion bound for it")
            else:
                out[o, jm.idx_v] = tail
            tail += float(np.linalg.norm(pm.jointPlacements[j].translation))
            j = pm.parents[j]
    return out


def _chain(model: RobotModel, obj: int) -> np.ndarray:
    """Which joints (nv,) move collision object ``obj``."""
    pm = model.pin
    out = np.zeros(model.nv, dtype=bool)
    j = model.geometry.geometryObjects[obj].parentJoint
    while j > 0:
        out[pm.joints[j].idx_v] = True
        j = pm.parents[j]
    return out


def pair_rates(model: RobotModel, pairs: Sequence[tuple[int, int | None]]) -> np.ndarray:
    """Per pair (a, b) of collision objects (b None: a static object of the environment),
    the rate (pairs × nv) that bounds the change of its distance: from ``q0`` to ``q`` the
    pair's distance changes by at most ``rate . |q - q0|`` (m).

    Against the environment that is the travel of ``a`` (:func:`reach_matrix`). For two
    objects of the arm a joint that moves both moves them rigidly together and leaves
    their distance unchanged, so only the joints that move one of them count: the travel
    of ``a`` over the joints that do not move ``b``, plus that of ``b`` over those that do
    not move ``a``. The distance of two solids changes by at most the largest displacement
    of a point of each, and along the straight joint-space segment from ``q0`` to ``q`` a
    point of ``o`` travels at most ``sum_j R[o, j] |dq_j|``."""
    reach = reach_matrix(model)
    out = np.zeros((len(pairs), model.nv))
    for k, (a, b) in enumerate(pairs):
        if b is None:
            out[k] = reach[a]
        else:
            ca, cb = _chain(model, a), _chain(model, b)
            out[k] = np.where(cb, 0.0, reach[a]) + np.where(ca, 0.0, reach[b])
    return out


class CollisionScene:
    """Signed distances of the table, obstacle and self pairs at a configuration.

    :meth:`evaluate` places the geometry once and fills :attr:`minima` (a list: the exact
    minimum per category, inf for a category without pairs) and :attr:`closest` (the index
    of its pair in the category, -1 if none). ``cull=False`` evaluates every pair every time
    (the reference the culling is tested against)."""

    def __init__(self, model: RobotModel, table_height: float | None,
                 obstacles: Sequence[Box] = (), *, cull: bool = True) -> None:
        self.model = model
        self.cull = cull
        objs = model.geometry.geometryObjects
        moving = moving_objects(model)
        pairs: list[tuple[int, int | None]] = []
        # table
        gm = model.geometry.copy()
        gm.removeAllCollisionPairs()
        names: list[str] = []
        if table_height is not None:
            if not math.isfinite(table_height):
                raise ValueError(f"table height {table_height!r} must be a finite number (m)")
            top = coal.Halfspace(np.array([0.0, 0.0, 1.0]), float(table_height))
            t = gm.addGeometryObject(pin.GeometryObject("table", 0, pin.SE3.Identity(), top))
            for k in moving:
                gm.addCollisionPair(pin.CollisionPair(k, t))
                names.append(f"{objs[k].name} ~ table")
                pairs.append((k, None))
        self.table = _Scene(gm, pin.GeometryData(gm), tuple(names), 0)
        # obstacles
        gm = model.geometry.copy()
        gm.removeAllCollisionPairs()
        names = []
        for box in obstacles:
            shape = coal.Box(*(float(s) for s in box.size))
            placement = pin.SE3(np.array(box.pose[:3, :3]), np.array(box.pose[:3, 3]))
            b = gm.addGeometryObject(pin.GeometryObject(f"obstacle:{box.name}", 0, placement,
                                                        shape))
            for k in moving:
                gm.addCollisionPair(pin.CollisionPair(k, b))
                names.append(f"{objs[k].name} ~ obstacle '{box.name}'")
                pairs.append((k, None))
        self.obstacles = _Scene(gm, pin.GeometryData(gm), tuple(names), len(pairs) - len(names))
        # self
        gm = model.geometry.copy()
        gm.removeAllCollisionPairs()
        names = []
        for a, b in non_neighbour_pairs(model):
            gm.addCollisionPair(pin.CollisionPair(a, b))
            names.append(f"{objs[a].name} ~ {objs[b].name}")
            pairs.append((a, b))
        self.self = _Scene(gm, pin.GeometryData(gm), tuple(names), len(pairs) - len(names))
        self.categories: tuple[_Scene, ...] = (self.table, self.obstacles, self.self)
        self._live = tuple(s for s in self.categories if not s.empty)
        self._data = model.pin.createData()
        self._qpin = pin.neutral(model.pin)
        n = len(pairs)
        #: per pair (table, obstacle, self pairs in that order): the distance rate of
        #: :func:`pair_rates`, and a lower bound on its distance at the configuration of the
        #: last :meth:`evaluate` (coal's value where it was evaluated and apart)
        self.rates = pair_rates(model, pairs)
        self.lower = np.full(n, -math.inf)
        #: per category (:data:`CATEGORIES` order): exact minimum and its pair's index
        self.minima = [math.inf, math.inf, math.inf]
        self.closest = [-1, -1, -1]
        #: pairs passed to coal, over all evaluations (the culling's effect)
        self.pairs_evaluated = 0
        # per pair: (category position, geometry, data, index in the category)
        self._pair = [(c, s.geometry, s.data, i) for c, s in enumerate(self.categories)
                      for i in range(len(s.names))]
        self._starts = np.array([s.start for s in self._live], dtype=np.intp)
        self._live_index = np.array([self.categories.index(s) for s in self._live],
                                    dtype=np.intp)
        self._reduced = np.zeros(len(self._live))
        self._q_eval = np.zeros(model.nv)
        self._have_eval = False
        self._dq = np.zeros(model.nv)
        self._change = np.zeros(n)
        self._threshold = np.zeros(n)
        self._mask = np.zeros(n, dtype=bool)

    @property
    def pair_count(self) -> int:
        return len(self._pair)

    def place(self, q: np.ndarray) -> None:
        """Forward kinematics and the placements of every category for model joint values
        ``q`` (trusted: finite, length nv)."""
        m = self.model.pin
        pin.forwardKinematics(m, self._data, self.model.to_pinocchio(q, self._qpin))
        for s in self._live:
            pin.updateGeometryPlacements(m, self._data, s.geometry, s.data)

    def evaluate(self, q: np.ndarray, *, every_pair: bool = False) -> list[float]:
        """Exact category minima at model joint values ``q`` (trusted: finite, length nv)
        into :attr:`minima` (returned) and :attr:`closest`; see the module docstring for
        which pairs are passed to coal (``every_pair``: all of them)."""
        self.place(q)
        minima, closest = self.minima, self.closest
        n = len(self._pair)
        if not n:
            minima[:] = (math.inf, math.inf, math.inf)
            return minima
        best = [math.inf, math.inf, math.inf]
        if self.cull and self._have_eval and not every_pair:
            count = self._culled(q, best, closest)
        else:
            count = 0
        if not count:
            self._every_pair(best, closest)
            count = n
        self._q_eval[:] = q
        self._have_eval = self.cull
        self.pairs_evaluated += count
        minima[:] = best
        return minima

    def _culled(self, q: np.ndarray, best: list[float], closest: list[int]) -> int:
        """The pairs the bounds leave (module docstring); returns how many were evaluated,
        0 if that would be most of them (then :meth:`_every_pair` is cheaper)."""
        lower, pair = self.lower, self._pair
        dq, change, threshold, mask = self._dq, self._change, self._threshold, self._mask
        np.subtract(q, self._q_eval, out=dq)
        np.abs(dq, out=dq)
        np.dot(self.rates, dq, out=change)
        lower -= change  # valid at q now
        distance = pin.computeDistance
        # the pair closest at the last evaluation first: its distance bounds the minimum
        first = []
        for c, s in enumerate(self.categories):
            if s.empty:
                continue
            k = s.start + closest[c]
            _, g, gd, i = pair[k]
            d = distance(g, gd, i).min_distance
            lower[k] = d if d > 0.0 else -math.inf
            best[c] = d
            first.append(k)
            threshold[s.start:s.start + len(s.names)] = (d + CULL_SLACK
                                                         + COAL_RELATIVE * abs(d))
        np.less(lower, threshold, out=mask)
        for k in first:
            mask[k] = False
        candidates = mask.nonzero()[0].tolist()
        if len(candidates) + len(first) > FULL_SHARE * len(pair):
            return 0
        for k in candidates:
            c, g, gd, i = pair[k]
            d = distance(g, gd, i).min_distance
            # in contact: coal's depth is EPA's estimate, no bound; the sign is used
            lower[k] = d if d > 0.0 else -math.inf
            if d < best[c]:
                best[c], closest[c] = d, i
        count = len(first) + len(candidates)
        # contact: every pair of the category, so a penetration never rests on a bound
        for c, s in enumerate(self.categories):
            if best[c] > 0.0 or s.empty:
                continue
            done = set(candidates).union(first)
            for k in range(s.start, s.start + len(s.names)):
                if k not in done:
                    _, g, gd, i = pair[k]
                    d = distance(g, gd, i).min_distance
                    lower[k] = d if d > 0.0 else -math.inf
                    count += 1
                    if d < best[c]:
                        best[c], closest[c] = d, i
        return count

    def _every_pair(self, best: list[float], closest: list[int]) -> None:
        """Every pair, coal's loop (in C++) per category; bounds refreshed when culling."""
        for c, s in enumerate(self.categories):
            if s.empty:
                closest[c] = -1
                continue
            k = pin.computeDistances(s.geometry, s.data)
            results = s.data.distanceResults
            best[c], closest[c] = results[k].min_distance, k
            if self.cull:
                d = np.array([r.min_distance for r in results])
                self.lower[s.start:s.start + len(s.names)] = np.where(d > 0.0, d, -math.inf)

    def reduce(self, values: np.ndarray, ufunc: np.ufunc, empty: float,
               out: np.ndarray) -> np.ndarray:
        """Per category into ``out`` (3,): ``ufunc`` (``np.minimum``, ``np.maximum``)
        reduced over the per-pair ``values`` of its pairs; ``empty`` for a category without
        pairs."""
        if len(self._live) == 3:
            return ufunc.reduceat(values, self._starts, out=out)
        out.fill(empty)
        if len(self._live):
            ufunc.reduceat(values, self._starts, out=self._reduced)
            out[self._live_index] = self._reduced
        return out

    def pair_name(self, category: int) -> str:
        """The name of the closest pair of ``category`` at the last :meth:`evaluate`."""
        k = self.closest[category]
        return self.categories[category].names[k] if k >= 0 else ""

    def all_distances(self, scene: _Scene, q: np.ndarray) -> np.ndarray:
        """Signed distance of every pair of ``scene`` at ``q`` (tests and reports)."""
        if scene.empty:
            return np.empty(0)
        self.evaluate(q, every_pair=True)
        return np.array([r.min_distance for r in scene.data.distanceResults])
