"""The monitor's verdict on one commanded configuration: physical truth, no margins.

A command is **unsafe** when, at the commanded model joint values ``q``,

- a joint is outside its URDF position limits by more than ``limit_tolerance``;
- a joint's commanded speed exceeds its URDF velocity limit by more than the fraction
  ``velocity_tolerance`` (the speed is given by the caller: step distance / step time, the
  ramp velocity, or the commanded velocity);
- any collision object of a moving link comes within ``contact_tolerance`` of the table top
  (distance <= tolerance: touching or penetrating), of a scene obstacle, or of a collision
  object on a non-neighbouring link (exact geometry, :mod:`.collision`).

The guard's conservative margins (its sphere model, table margin, soft limits) do not enter:
the monitor is the second channel that says whether the geometry actually touches. The
:class:`Judgement` also carries the three smallest distances and their pairs, so a summary
can show how close the commands came.
"""

from __future__ import annotations

import math
import operator
from collections.abc import Sequence
from dataclasses import dataclass, field

import numpy as np

from modelctl.model import RobotModel
from modelctl.monitor.collision import CollisionScene
from modelctl.scene.obstacle import Box

_le, _gt = operator.le, operator.gt


@dataclass(slots=True)
class Judgement:
    """The verdict on one configuration; :meth:`Judge.judge` reuses one instance."""

    safe: bool = True
    reasons: list[str] = field(default_factory=list)
    table_clearance: float = math.inf
    table_pair: str = ""
    obstacle_distance: float = math.inf
    obstacle_pair: str = ""
    self_distance: float = math.inf
    self_pair: str = ""

    @property
    def reason(self) -> str:
        """One line naming every violated rule (empty when safe)."""
        return "; ".join(self.reasons)


class Judge:
    """Exact judge of commanded configurations (see the module docstring).

    ``cull`` is the scene's choice of the pairs passed to coal
    (:class:`~modelctl.monitor.collision.CollisionScene`): the minima are exact either
    way; ``cull=False`` evaluates every pair (the reference in tests)."""

    def __init__(self, model: RobotModel, *, table_height: float | None,
                 obstacles: Sequence[Box] = (), contact_tolerance: float = 0.0,
                 limit_tolerance: float = 1e-3, velocity_tolerance: float = 0.05,
                 cull: bool = True) -> None:
        for name, value in (("contact_tolerance", contact_tolerance),
                            ("limit_tolerance", limit_tolerance),
                            ("velocity_tolerance", velocity_tolerance)):
            if not (math.isfinite(value) and value >= 0.0):
                raise ValueError(f"{name} {value!r} must be a non-negative number")
        self.model = model
        self.scene = CollisionScene(model, table_height, obstacles, cull=cull)
        self.contact_tolerance = contact_tolerance
        self.limit_tolerance = limit_tolerance
        self.velocity_tolerance = velocity_tolerance
        # plain floats: the checks of a few joints are cheaper in Python than in numpy
        self._lo = [float(v) - limit_tolerance for v in model.lower]
        self._hi = [float(v) + limit_tolerance for v in model.upper]
        self._vmax = [float(v) * (1.0 + velocity_tolerance) for v in model.velocity_limit]
        self._names = model.joint_names
        self.result = Judgement()

    def limits(self, q: np.ndarray | list[float],
               speed: np.ndarray | list[float] | None = None) -> bool:
        """The cheap rules alone: finite values, position limits and commanded speeds
        (as :meth:`judge`). Their reasons go into :attr:`result` (its distances are left as
        they were); returns whether ``q`` is finite (the geometry can be judged). Lists of
        floats are taken as they are (the monitor's per-command path)."""
        r = self.result
        if r.reasons:
            r.reasons.clear()
        values = q.tolist() if isinstance(q, np.ndarray) else q
        nv = len(self._names)
        # one pass over plain floats (NaN fails the comparisons too); the details only when
        # a rule may be broken
        if (len(values) != nv or not all(map(_le, self._lo, values))
                or not all(map(_le, values, self._hi))):
            return self._limit_reasons(values, speed)
        if speed is not None:
            speeds = speed.tolist() if isinstance(speed, np.ndarray) else speed
            if len(speeds) != nv or any(map(_gt, speeds, self._vmax)):
                return self._limit_reasons(values, speed)
        r.safe = True
        return True

    def _limit_reasons(self, values: list[float],
                       speed: np.ndarray | list[float] | None) -> bool:
        """:meth:`limits` when a rule may be violated: every reason, one per joint."""
        r = self.result
        reasons = r.reasons
        for what, v in (("joint values", values), ("speeds", speed)):
            if v is not None and len(v) != len(self._names):
                raise ValueError(f"{len(v)} {what} for the {len(self._names)} joints "
                                 f"{', '.join(self._names)}")
        if not all(math.isfinite(v) for v in values):
            bad = [n for n, v in zip(self._names, values, strict=True) if not math.isfinite(v)]
            reasons.append(f"non-finite joint values for {', '.join(bad)}")
            r.safe = False
            return False
        for n, v, lo, hi in zip(self._names, values, self.model.lower, self.model.upper,
                                strict=True):
            if not lo - self.limit_tolerance <= v <= hi + self.limit_tolerance:
                reasons.append(f"{n} = {v:.4f} outside its limits [{lo:.4f}, {hi:.4f}]")
        if speed is not None:
            for n, v, vmax in zip(self._names, speed, self.model.velocity_limit, strict=True):
                if v > vmax * (1.0 + self.velocity_tolerance):
                    reasons.append(f"{n} commanded at {v:.3f}/s, above its velocity limit "
                                   f"{vmax:.3f}/s")
        r.safe = not reasons
        return True

    def judge(self, q: np.ndarray, speed: np.ndarray | None = None) -> Judgement:
        """Judge model joint values ``q`` (nv,), commanded at ``speed`` (nv,; |rad/s| or
        |m/s|, NaN where not judged). Returns the reused :class:`Judgement`."""
        if self.limits(q, speed):
            self.geometry(q)
        return self.result

    def geometry(self, q: np.ndarray) -> Judgement:
        """The exact geometry at finite ``q`` after :meth:`limits`: its distances and
        contact reasons join those of the limits in :attr:`result` (returned)."""
        r = self.result
        reasons = r.reasons
        scene = self.scene
        r.table_clearance, r.obstacle_distance, r.self_distance = scene.evaluate(q)
        r.table_pair, r.obstacle_pair, r.self_pair = (scene.pair_name(0), scene.pair_name(1),
                                                      scene.pair_name(2))
        tol = self.contact_tolerance
        if r.table_clearance <= tol:
            reasons.append(f"{r.table_pair}: {_contact(r.table_clearance)}")
        if r.obstacle_distance <= tol:
            reasons.append(f"{r.obstacle_pair}: {_contact(r.obstacle_distance)}")
        if r.self_distance <= tol:
            reasons.append(f"{r.self_pair}: {_contact(r.self_distance)}")
        r.safe = not reasons
        return r


def _contact(d: float) -> str:
    if d < 0.0:
        return f"penetrates {-d * 1000:.1f} mm"
    return f"{d * 1000:.2f} mm apart (touching)"
