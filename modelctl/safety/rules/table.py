"""The table top (thesis §8.1): nothing that can reach down may go below it.

The thesis checks the tool tip's z against z_min. Here every sphere of a moving link
(z - r >= z_min) and each configured point (the cutter tip: z >= z_min) is checked, so
no part of the arm can be pushed into the table, not only its tip.
"""

from __future__ import annotations

import numpy as np

from modelctl.safety import kernels
from modelctl.safety.rules.base import Rule
from modelctl.safety.spheres import SphereModel
from modelctl.safety.state import SafetyState
from modelctl.safety.verdict import Status


class TableTop(Rule):
    """z - r >= z_min for every moving sphere, z >= z_min for every table point."""

    name = "table"
    status = Status.REJECTED_TABLE

    def __init__(self, z_min: float, spheres: SphereModel | None,
                 point_names: tuple[str, ...] = ()) -> None:
        self.z_min = z_min
        names = list(spheres.names) if spheres is not None else []
        radii = list(spheres.radii) if spheres is not None else []
        # spheres are sorted by joint, so the world-fixed ones (joint 0) come first
        self.first = int(np.count_nonzero(spheres.joints == 0)) if spheres is not None else 0
        self.names = tuple(names[self.first:]) + tuple(point_names)
        self.lift = np.array(radii[self.first:] + [0.0] * len(point_names)) + z_min
        self.rows = len(self.names)
        self._m = np.empty(self.rows)

    def _margins(self, state: SafetyState) -> np.ndarray:
        kernels.height_margins(state.points, self.first, self.lift, self._m)
        return self._m

    def margin(self, state: SafetyState) -> float:
        return kernels.height_margins(state.points, self.first, self.lift, self._m)

    def detail(self, state: SafetyState) -> str:
        m = self._margins(state)
        k = int(np.argmin(m))
        return f"{self.names[k]}: lowest point at z = {m[k] + self.z_min:.4f} m, lowest " \
               f"allowed z_min = {self.z_min:.4f} m"

    def linearize(self, state: SafetyState, G: np.ndarray, h: np.ndarray, tighten: float
                  ) -> None:
        # margin + dz/dq dq >= tighten  <=>  -dz/dq dq <= margin - tighten
        state.ensure_jacobians()
        kernels.height_rows(state.point_jacobians, state.points, self.first, self.lift,
                            tighten, G, h)
