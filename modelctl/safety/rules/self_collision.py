"""Self-collision with the sphere model (thesis §8.2)."""

from __future__ import annotations

import numpy as np

from modelctl.safety import kernels
from modelctl.safety.rules.base import Rule
from modelctl.safety.spheres import SphereModel
from modelctl.safety.state import SafetyState
from modelctl.safety.verdict import Status


class SelfCollision(Rule):
    """|c_i - c_j| - r_i - r_j - buffer >= 0 for every checked sphere pair.

    The margin is the smallest pair margin; :meth:`pair` names the body pair giving it
    (e.g. "base_link-link3", the thesis's collision code). The QP gets the ``rows``
    closest pairs, linearised: d + n^T (J_i - J_j) dq >= limit, n = (c_i - c_j) / d.
    """

    name = "self_collision"
    status = Status.REJECTED_SELF_COLLISION

    def __init__(self, spheres: SphereModel, rows: int = 8) -> None:
        self.spheres = spheres
        self.rows = min(rows, len(spheres.pair_i))
        #: the sphere pairs of the last linearisation, one per row
        self.active = np.arange(self.rows)

    def margin(self, state: SafetyState) -> float:
        k = state.worst_pair
        return float(state.pair_margins[k]) if k >= 0 else np.inf

    def _worst(self, state: SafetyState) -> int:
        return state.worst_pair

    def detail(self, state: SafetyState) -> str:
        k = self._worst(state)
        return f"{self.spheres.describe(k)} ({self.spheres.code(k)}), margin " \
               f"{state.pair_margins[k]:.4f} m"

    def pair(self, state: SafetyState) -> str | None:
        return self.spheres.code(self._worst(state)) if len(state.pair_margins) else None

    def linearize(self, state: SafetyState, G: np.ndarray, h: np.ndarray, tighten: float
                  ) -> None:
        if not self.rows:
            return
        state.ensure_jacobians()
        kernels.pair_rows(state.pair_margins, state.pair_differences, state.pair_table,
                          state.sphere_jacobians, self.active, G, h, tighten)
