"""The motion between two judged commands: a rigorous bound and conservative advancement.

Judging the commanded configurations alone misses a motion that passes through contact
between two safe targets (a large ramp move over a station, say). This module certifies
the joint-space segment from the previous judged configuration ``q_a`` to the new one
``q_b`` with a Lipschitz bound computed from the collision geometry itself:

- **reach**: for collision object ``o`` and joint ``j`` that moves it, every point ``x`` of
  ``o`` satisfies ``|x - o_j| <= R[o, j]`` in every configuration, where ``o_j`` is the
  joint's origin (on its axis) and ``R[o, j]`` = the lengths of the joint placements from
  ``j`` to ``o``'s joint + the object's offset in its joint frame + the object's bounding
  radius (cylinder ``sqrt(r^2 + h^2)``, box half-diagonal, sphere radius). A revolute joint
  turning by ``dq`` moves ``x`` by at most ``R[o, j] |dq|``; a prismatic one by ``|dq|``.
  Summing over the joints, along any path on which every joint moves monotonically from
  ``q_a`` to ``q_b`` (a straight step segment, or ramps of any speeds), every point of ``o``
  travels at most ``delta_o = sum_j R[o, j] |q_b,j - q_a,j|``;
- **pair bound**: the distance of a pair changes by at most the travel of its two objects
  (the table and obstacles do not move); over a category that is at most ``L`` = the
  largest object travel (table, obstacles) or twice it (self pairs). With the category
  minima ``d_a`` at ``q_a`` and ``d_b`` at ``q_b``, every configuration on such a path has
  ``d >= (d_a + d_b - L) / 2`` (closed form: from either end, the travel adds to ``L``);
- when that is not above the contact tolerance, **conservative advancement** along the
  straight segment: at ``s`` with minima ``d(s)`` (exact, coal), nothing on ``[s, s']``
  comes closer than ``tol + resolution`` for ``s' = s + (d(s) - tol - resolution) / L``;
  evaluate at ``s'`` and repeat until ``s' >= 1`` (certified) or ``d(s) <= tol + resolution``
  (contact on the way, at a configuration of the segment) or ``max_evaluations``
  (uncertified, reported as unsafe: fail safe). The straight segment is exactly the path of
  step moves with one step time for all joints (as the driver sends them); for ramp moves
  whose joints do not move in proportion the closed form still covers the path, the
  advancement only the straight segment between the targets.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import coal
import numpy as np

from modelctl.model import RobotModel
from modelctl.monitor.collision import CollisionScene, _Scene

#: category names in the order of :meth:`MotionBound.minima`
CATEGORIES = ("table", "obstacle", "self")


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
    (m/rad, or 1 for a prismatic joint); 0 where the joint does not move the object."""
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


@dataclass
class SweepResult:
    """Outcome of :meth:`MotionBound.check`."""

    safe: bool = True
    #: exact evaluations the advancement needed (0: the closed form certified it)
    evaluations: int = 0
    reason: str = ""
    #: the configuration on the segment where contact was found (model joint values)
    at: np.ndarray | None = None


class MotionBound:
    """Certifies the motion between two judged configurations (module docstring)."""

    def __init__(self, scene: CollisionScene, *, tolerance: float = 0.0,
                 resolution: float = 1e-4, max_evaluations: int = 100) -> None:
        if not (math.isfinite(resolution) and resolution > 0):
            raise ValueError(f"sweep resolution {resolution!r} must be > 0 m")
        if max_evaluations < 1:
            raise ValueError("max_evaluations must be at least 1")
        self.scene = scene
        self.tolerance = tolerance
        self.resolution = resolution
        self.max_evaluations = max_evaluations
        self._reach = reach_matrix(scene.model)
        self._scenes: tuple[_Scene, ...] = (scene.table, scene.obstacles, scene.self)
        # a table or obstacle pair has one moving object, a self pair two
        self._movers = np.array([0.0 if s.empty else (2.0 if s is scene.self else 1.0)
                                 for s in self._scenes])
        nv = self._reach.shape[1]
        self._travel = np.zeros(self._reach.shape[0])
        self._dq = np.zeros(nv)
        self._abs = np.zeros(nv)
        self._q = np.zeros(nv)
        self._d = np.zeros(3)
        self._L = np.zeros(3)
        self.result = SweepResult()

    def rates(self, dq: np.ndarray) -> np.ndarray:
        """Per category, a bound on the change of any pair distance over a monotone motion
        ``dq``: the largest object travel (table, obstacles) or twice it (self); a reused
        array."""
        np.abs(dq, out=self._abs)
        np.dot(self._reach, self._abs, out=self._travel)
        return np.multiply(self._movers, self._travel.max(), out=self._L)

    def minima(self, q: np.ndarray, out: np.ndarray) -> list[int]:
        """Exact category minima at ``q`` into ``out`` (3,); returns the pair indices."""
        self.scene.place(q)
        ks = []
        for c, s in enumerate(self._scenes):
            out[c], k = self.scene.closest(s)
            ks.append(k)
        return ks

    def check(self, q_a: np.ndarray, d_a: np.ndarray, q_b: np.ndarray,
              d_b: np.ndarray) -> SweepResult:
        """Certify the motion from ``q_a`` (category minima ``d_a``) to ``q_b`` (``d_b``);
        both ends are judged configurations. Returns the reused :class:`SweepResult`."""
        res = self.result
        res.safe, res.evaluations, res.reason, res.at = True, 0, "", None
        np.subtract(q_b, q_a, out=self._dq)
        L = self.rates(self._dq)
        tol = self.tolerance
        if np.all((d_a + d_b - L) / 2.0 > tol):
            return res
        floor = tol + self.resolution
        s, d = 0.0, d_a.copy()
        while True:
            with np.errstate(divide="ignore"):
                step = float(np.min(np.where(L > 0, (d - floor) / L, np.inf)))
            s += step
            if s >= 1.0:
                return res
            if res.evaluations >= self.max_evaluations:
                res.safe = False
                res.reason = (f"the motion from the previous command could not be certified "
                              f"in {self.max_evaluations} exact checks (at {s:.1%} of the way, "
                              f"closest {float(d.min()) * 1000:.1f} mm)")
                return res
            np.add(q_a, s * self._dq, out=self._q)
            ks = self.minima(self._q, self._d)
            d[:] = self._d
            res.evaluations += 1
            if (d <= floor).any():
                c = int(np.argmin(d - floor))
                pair = self._scenes[c].names[ks[c]]
                res.safe = False
                res.at = self._q.copy()
                res.reason = (f"the motion from the previous command passes through contact "
                              f"at {s:.1%} of the way: {pair} at {d[c] * 1000:.1f} mm")
                return res
