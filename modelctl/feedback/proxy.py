"""A spring for what the guard changed (dVRK's virtual fixture: F = −k (goal − measured)).

When the guard refuses, holds or projects a command, the arm did not go where the
strategy asked: Δq = q_asked − q_sent. Mapped to the stylus (:meth:`~.mapping.StylusMap.
displacement`), the force −k Δx pulls the stylus back toward what the arm could do, so
the operator feels how far they push beyond the boundary. While the guard accepts the
command the proxy is zero (the smoothing's lag behind the stylus is no intervention and
is not felt).
"""

from __future__ import annotations

import numpy as np

from modelctl.feedback.mapping import StylusMap


class ProxyForce:
    """−``stiffness`` · the stylus displacement of what the guard refused (N/m)."""

    def __init__(self, stiffness: float, nv: int) -> None:
        self.stiffness = float(stiffness)
        self._dq = np.zeros(nv)
        self._dx = np.zeros(3)

    def add(self, q_asked: np.ndarray, q_sent: np.ndarray, smap: StylusMap,
            out: np.ndarray) -> float:
        """Add the proxy force to ``out`` (N); its magnitude."""
        if self.stiffness <= 0.0:
            return 0.0
        np.subtract(q_asked, q_sent, out=self._dq)
        smap.displacement(self._dq, self._dx)
        self._dx *= -self.stiffness
        out += self._dx
        return float(np.linalg.norm(self._dx))
