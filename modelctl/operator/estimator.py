"""What the operator learns of the strategy: a linear model of the cutter's response.

A person does not know the command strategy; they learn from what they see how the tool
answers the stylus. The model covers both kinds of strategy of thesis §6:

    ṗ ≈ M ṡ + R (s − s_e)

with s the stylus joints, s_e where the deadman was last pressed, ṗ the cutter-tip
velocity: M is the position-position part (eq. 6.2 through the arm's Jacobian), R the
position-speed part (eq. 6.5 linearised). It is learned on windows of a few tenths of a
second (Δp = M Δs + R ∫(s − s_e) dt over the window), which tolerates the lag of the
smoothing better than instantaneous velocities: Θ = [M R] (3×6) by recursive least
squares with exponential forgetting, bounded so that a poor stretch of data cannot make
it explode.
"""

from __future__ import annotations

import numpy as np


class ResponseModel:
    """Recursive least squares for y = Θ φ, y ∈ R³, φ ∈ R⁶, with forgetting ``lam``."""

    def __init__(self, lam: float = 0.95, p0: float = 50.0, bound: float = 5.0) -> None:
        self.theta = np.zeros((3, 6))
        self.P = np.eye(6) * p0
        self.lam = lam
        self.p0 = p0
        self.bound = bound
        self.updates = 0
        self._Pphi = np.zeros(6)
        #: which columns of Θ may be non-zero (the familiarisation decides)
        self.structure = np.ones(6, dtype=bool)

    @property
    def M(self) -> np.ndarray:  # noqa: N802  (the symbols of the model)
        return self.theta[:, :3]

    @property
    def R(self) -> np.ndarray:  # noqa: N802
        return self.theta[:, 3:]

    def seed(self, M: np.ndarray, R: np.ndarray) -> None:
        """Start from the probes' estimate."""
        self.theta[:, :3] = M
        self.theta[:, 3:] = R
        self.P[:] = np.eye(6) * (self.p0 * 0.1)

    def update(self, phi: np.ndarray, y: np.ndarray) -> None:
        P = self.P
        Pphi = np.dot(P, phi, out=self._Pphi)
        denom = self.lam + float(phi @ Pphi)
        k = Pphi / denom
        err = y - self.theta @ phi
        self.theta += np.outer(err, k)
        P -= np.outer(k, Pphi)
        P /= self.lam
        # keep the covariance bounded (no wind-up when the excitation is poor) and the
        # estimate physical (no cutter moves metres per radian of stylus)
        trace = float(np.trace(P))
        if trace > 6 * self.p0:
            P *= 6 * self.p0 / trace
        np.clip(self.theta, -self.bound, self.bound, out=self.theta)
        self.theta[:, ~self.structure] = 0.0
        self.updates += 1

    def stylus_velocity(self, v_wanted: np.ndarray, d: np.ndarray, horizon: float,
                        damping: float) -> np.ndarray:
        """The stylus joint velocity that makes the predicted cutter velocity, ``horizon``
        seconds ahead, ``v_wanted``: (M + R T) ṡ = v − R d, damped least squares."""
        A = self.M + self.R * horizon
        b = v_wanted - self.R @ d
        AtA = A.T @ A
        scale = max(float(np.trace(AtA)) / 3.0, 1e-9)
        return np.linalg.solve(AtA + np.eye(3) * damping * scale, A.T @ b)
