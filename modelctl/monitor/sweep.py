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
- **pair bound** (:func:`~modelctl.monitor.collision.pair_rates`): the distance of a pair
  changes by at most the travel of its two objects (the table and obstacles do not move;
  of two arm objects only the joints that move one of them count: a joint moving both
  moves them rigidly together), ``L_p = r_p . |q_b - q_a|``; over a category at most
  ``L`` = the largest ``L_p`` of its pairs (:meth:`MotionBound.rates`). The same bound holds
  from ``q_a`` to every configuration in the joint-space box between ``q_a`` and ``q_b``
  (each joint between its two values): the straight segment to it is monotone and shorter
  per joint. With the category minima ``d_a`` at ``q_a`` and ``d_b`` at ``q_b`` (or lower
  bounds on them), every configuration on such a path has ``d >= (d_a + d_b - L) / 2``
  (closed form: from either end, the travel adds to ``L``);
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

import numpy as np

from modelctl.monitor.collision import (
    CATEGORIES,
    CollisionScene,
    bounding_radius,
    pair_rates,
    reach_matrix,
)

__all__ = ["CATEGORIES", "MotionBound", "SweepResult", "bounding_radius", "pair_rates",
           "reach_matrix"]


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
        nv = scene.model.nv
        self._change = np.zeros(scene.pair_count)
        self._dq = np.zeros(nv)
        self._abs = np.zeros(nv)
        self._q = np.zeros(nv)
        self._d = np.zeros(3)
        self._L = np.zeros(3)
        self.result = SweepResult()

    def rates(self, dq: np.ndarray) -> np.ndarray:
        """Per category, a bound on the change of any pair distance over a monotone motion
        ``dq``: the largest ``r_p . |dq|`` of its pairs (0 for a category without pairs); a
        reused array."""
        np.abs(dq, out=self._abs)
        np.dot(self.scene.rates, self._abs, out=self._change)
        return self.scene.reduce(self._change, np.maximum, 0.0, self._L)

    def minima(self, q: np.ndarray, out: np.ndarray) -> list[int]:
        """Exact category minima at ``q`` into ``out`` (3,); returns the pair indices."""
        out[:] = self.scene.evaluate(q)
        return list(self.scene.closest)

    def check(self, q_a: np.ndarray, d_a: np.ndarray, q_b: np.ndarray,
              d_b: np.ndarray) -> SweepResult:
        """Certify the motion from ``q_a`` (category minima ``d_a``, or lower bounds on
        them) to ``q_b`` (``d_b``); both ends are judged configurations. Returns the reused
        :class:`SweepResult`."""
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
            s += max(step, 0.0)  # a start already within the floor: contact at 0 %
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
                pair = self.scene.categories[c].names[ks[c]]
                res.safe = False
                res.at = self._q.copy()
                res.reason = (f"the motion from the previous command passes through contact "
                              f"at {s:.1%} of the way: {pair} at {d[c] * 1000:.1f} mm")
                return res
