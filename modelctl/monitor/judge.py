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
from collections.abc import Sequence
from dataclasses import dataclass, field

import numpy as np

from modelctl.model import RobotModel
from modelctl.monitor.collision import CollisionScene
from modelctl.scene.obstacle import Box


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
    """Exact judge of commanded configurations (see the module docstring)."""

    def __init__(self, model: RobotModel, *, table_height: float | None,
                 obstacles: Sequence[Box] = (), contact_tolerance: float = 0.0,
                 limit_tolerance: float = 1e-3, velocity_tolerance: float = 0.05) -> None:
        for name, value in (("contact_tolerance", contact_tolerance),
                            ("limit_tolerance", limit_tolerance),
                            ("velocity_tolerance", velocity_tolerance)):
            if not (math.isfinite(value) and value >= 0.0):
                raise ValueError(f"{name} {value!r} must be a non-negative number")
        self.model = model
        self.scene = CollisionScene(model, table_height, obstacles)
        self.contact_tolerance = contact_tolerance
        self.limit_tolerance = limit_tolerance
        self.velocity_tolerance = velocity_tolerance
        self._lo = np.array(model.lower) - limit_tolerance
        self._hi = np.array(model.upper) + limit_tolerance
        self._vmax = np.array(model.velocity_limit) * (1.0 + velocity_tolerance)
        self._names = model.joint_names
        self.result = Judgement()

    def judge(self, q: np.ndarray, speed: np.ndarray | None = None) -> Judgement:
        """Judge model joint values ``q`` (nv,), commanded at ``speed`` (nv,; |rad/s| or
        |m/s|, NaN where not judged). Returns the reused :class:`Judgement`."""
        r = self.result
        reasons = r.reasons
        reasons.clear()
        if not np.isfinite(q).all():
            bad = [n for n, v in zip(self._names, q, strict=True) if not math.isfinite(v)]
            reasons.append(f"non-finite joint values for {', '.join(bad)}")
            r.safe = False
            return r
        if (q < self._lo).any() or (q > self._hi).any():
            for n, v, lo, hi in zip(self._names, q, self.model.lower, self.model.upper,
                                    strict=True):
                if not lo - self.limit_tolerance <= v <= hi + self.limit_tolerance:
                    reasons.append(f"{n} = {v:.4f} outside its limits [{lo:.4f}, {hi:.4f}]")
        if speed is not None and (speed > self._vmax).any():
            for n, v, vmax in zip(self._names, speed, self.model.velocity_limit, strict=True):
                if v > vmax * (1.0 + self.velocity_tolerance):
                    reasons.append(f"{n} commanded at {v:.3f}/s, above its velocity limit "
                                   f"{vmax:.3f}/s")
        scene = self.scene
        scene.place(q)
        tol = self.contact_tolerance
        d, k = scene.closest(scene.table)
        r.table_clearance, r.table_pair = d, scene.table.names[k] if k >= 0 else ""
        if d <= tol:
            reasons.append(f"{r.table_pair}: {_contact(d)}")
        d, k = scene.closest(scene.obstacles)
        r.obstacle_distance, r.obstacle_pair = d, scene.obstacles.names[k] if k >= 0 else ""
        if d <= tol:
            reasons.append(f"{r.obstacle_pair}: {_contact(d)}")
        d, k = scene.closest(scene.self)
        r.self_distance, r.self_pair = d, scene.self.names[k] if k >= 0 else ""
        if d <= tol:
            reasons.append(f"{r.self_pair}: {_contact(d)}")
        r.safe = not reasons
        return r


def _contact(d: float) -> str:
    if d < 0.0:
        return f"penetrates {-d * 1000:.1f} mm"
    return f"{d * 1000:.2f} mm apart (touching)"
