"""Joint position limits: the URDF's, less a host-side margin."""

from __future__ import annotations

import numpy as np

from modelctl.model import RobotModel
from modelctl.safety import kernels
from modelctl.safety.rules.base import Rule
from modelctl.safety.state import SafetyState
from modelctl.safety.verdict import Status


class JointLimits(Rule):
    """lower + margin <= q <= upper - margin for every joint."""

    name = "joint_limits"
    status = Status.REJECTED_LIMIT

    def __init__(self, model: RobotModel, margin: float = 0.01) -> None:
        self.names = model.joint_names
        self.lower = model.lower + margin
        self.upper = model.upper - margin
        if np.any(self.lower >= self.upper):
            bad = [n for n, lo, hi in zip(self.names, self.lower, self.upper, strict=True)
                   if lo >= hi]
            raise ValueError(f"[limits] margin {margin} leaves no range for {', '.join(bad)}")
        self._below = np.empty(model.nv)
        self._gap = np.empty(model.nv)

    def _gaps(self, q: np.ndarray) -> np.ndarray:
        """Distance of each joint to its nearer limit (negative outside)."""
        np.subtract(q, self.lower, out=self._below)
        np.subtract(self.upper, q, out=self._gap)
        return np.minimum(self._below, self._gap, out=self._gap)

    def margin(self, state: SafetyState) -> float:
        return kernels.box_margin(state.q, self.lower, self.upper)

    def detail(self, state: SafetyState) -> str:
        k = int(np.argmin(self._gaps(state.q)))
        return f"{self.names[k]} = {state.q[k]:.4f} rad, range {self.lower[k]:.4f} .. " \
               f"{self.upper[k]:.4f}"

    def bounds(self, state: SafetyState, lb: np.ndarray, ub: np.ndarray, tighten: float
               ) -> None:
        # lower + tighten <= q + dq <= upper - tighten (exact: the rule is linear in dq)
        kernels.limit_bounds(state.q, self.lower, self.upper, tighten, lb, ub)
