"""The rule interface."""

from __future__ import annotations

from abc import ABC, abstractmethod

import numpy as np

from modelctl.safety.state import SafetyState
from modelctl.safety.verdict import Status


class Rule(ABC):
    """One safety rule.

    - :meth:`margin`: signed margin of the configuration in ``state`` (m or rad; negative
      means violated);
    - :meth:`bounds` and :meth:`linearize`: the rule around the configuration in
      ``state`` as lb <= dq <= ub and ``rows`` inequalities G dq <= h, for a step dq of
      duration ``state.dt``; written into the caller's arrays so that the QP's structure
      is fixed once (``rows`` never changes). Each row's h is the margin that row keeps
      (minus ``tighten``): the QP (:mod:`..projection`) calls both with ``tighten = 0``
      and applies its own tightening, never more than a row's margin, so that dq = 0
      stays feasible from a safe configuration; a box is exact (it is linear in dq).
    """

    #: short name, used in verdicts and logs
    name: str = "rule"
    #: the status a command that violates this rule gets
    status: Status = Status.REJECTED_RULE
    #: number of inequality rows this rule contributes to the QP
    rows: int = 0

    @abstractmethod
    def margin(self, state: SafetyState) -> float:
        """Signed margin of ``state.q`` (negative = violated)."""

    def detail(self, state: SafetyState) -> str:
        """Which part of the rule decides the margin (for messages)."""
        return ""

    def pair(self, state: SafetyState) -> str | None:
        """A machine-readable code of the part (the sphere pair of the self-collision rule)."""
        return None

    def bounds(self, state: SafetyState, lb: np.ndarray, ub: np.ndarray, tighten: float
               ) -> None:
        """Intersect lb <= dq <= ub with this rule's box (default: no box)."""
        return None

    def linearize(self, state: SafetyState, G: np.ndarray, h: np.ndarray, tighten: float
                  ) -> None:
        """Write this rule's ``rows`` inequalities G dq <= h (default: none)."""
        return None

    def inequalities(self, state: SafetyState, tighten: float = 0.0
                     ) -> tuple[np.ndarray, np.ndarray]:
        """All of the rule as G dq <= h (box bounds as rows), freshly allocated."""
        nv = state.q.shape[0]
        lb, ub = np.full(nv, -np.inf), np.full(nv, np.inf)
        self.bounds(state, lb, ub, tighten)
        G = np.zeros((self.rows, nv))
        h = np.zeros(self.rows)
        self.linearize(state, G, h, tighten)
        box_rows = [(np.eye(nv)[k], ub[k]) for k in range(nv) if np.isfinite(ub[k])]
        box_rows += [(-np.eye(nv)[k], -lb[k]) for k in range(nv) if np.isfinite(lb[k])]
        if box_rows:
            G = np.vstack([G, np.array([r for r, _ in box_rows])])
            h = np.concatenate([h, [v for _, v in box_rows]])
        return G, h
