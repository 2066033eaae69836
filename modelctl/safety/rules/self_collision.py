"""Self-collision with the sphere model (thesis §8.2)."""

from __future__ import annotations

import numpy as np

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
        return float(state.pair_margins.min()) if len(state.pair_margins) else np.inf

    def _worst(self, state: SafetyState) -> int:
        return int(np.argmin(state.pair_margins))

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
        m = state.pair_margins
        closest = np.argpartition(m, self.rows - 1)[: self.rows] if self.rows < len(m) \
            else np.arange(len(m))
        self.active = closest
        # unit directions from the pair differences evaluate() computed, and the difference
        # of the two centre Jacobians as one product with the pair-difference matrix
        limit = self.spheres.pair_limit[closest]
        n = state.pair_differences[closest] / (m[closest] + limit)[:, None]
        nv = G.shape[1]
        Jd = (self.spheres.difference[closest] @ state.sphere_jacobians.reshape(-1, 3 * nv)
              ).reshape(-1, 3, nv)
        np.negative(np.einsum("ki,kiv->kv", n, Jd), out=G)
        np.subtract(m[closest], tighten, out=h)
