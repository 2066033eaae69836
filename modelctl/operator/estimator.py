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

The operator solves a damped least-squares system of Θ every cycle, but Θ changes only
at a learning step (a few times a second): the system's matrix is built once per Θ and
kept until :meth:`ResponseModel.update` or :meth:`ResponseModel.seed` changes Θ (change Θ
only through them). The per-cycle answer is computed by the same numpy calls on the same
arrays as a fresh build would be, so it is the same bit for bit.
"""

from __future__ import annotations

import numpy as np

try:   # np.linalg.solve's own kernel, without its per-call argument checks (~3× cheaper)
    from numpy.linalg import _umath_linalg

    _SOLVE1 = _umath_linalg.solve1
except (ImportError, AttributeError):       # a numpy without it: the public function
    _SOLVE1 = None


class DampedSystem:
    """A x = v for x by damped least squares, (AᵀA + λ s I) x = Aᵀ v with s the mean
    diagonal of AᵀA, for one A (3×3) and many v: the matrix is built once.

    :meth:`solve` is ``np.linalg.solve(lhs, A.T @ v)`` bit for bit (the same LAPACK gesv
    on the same arrays); a singular matrix (found once, here) is left to
    ``np.linalg.solve`` itself, so that it fails as it always did."""

    def __init__(self, A: np.ndarray, damping: float) -> None:
        self.At = A.T
        AtA = A.T @ A
        scale = max(float(np.trace(AtA)) / 3.0, 1e-9)
        self.lhs = AtA + np.eye(3) * damping * scale
        self._fast = _SOLVE1 is not None and _regular(self.lhs)

    def solve(self, v: np.ndarray) -> list[float]:
        """x for a float64 (3,) ``v``, as floats."""
        if self._fast:
            return _SOLVE1(self.lhs, self.At @ v, signature="dd->d").tolist()
        return np.linalg.solve(self.lhs, self.At @ v).tolist()


def _regular(a: np.ndarray) -> bool:
    """Whether LAPACK factors ``a`` without a zero pivot (what np.linalg.solve checks; it
    does not depend on the right-hand side)."""
    try:
        np.linalg.solve(a, np.zeros(a.shape[0]))
    except np.linalg.LinAlgError:
        return False
    return True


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
        # views of Θ (it is changed in place only) and the systems built from this Θ
        self._R = self.theta[:, 3:]
        self._systems: dict[object, DampedSystem] = {}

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
        self._systems.clear()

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
        self._systems.clear()

    def stylus_velocity(self, v_wanted: np.ndarray, d: np.ndarray, horizon: float,
                        damping: float) -> list[float]:
        """The stylus joint velocity that makes the predicted cutter velocity, ``horizon``
        seconds ahead, ``v_wanted``: (M + R T) ṡ = v − R d, damped least squares. Float64
        (3,) arrays in, three floats out."""
        key = (horizon, damping)
        system = self._systems.get(key)
        if system is None:
            system = self._systems[key] = DampedSystem(self.M + self.R * horizon, damping)
        return system.solve(v_wanted - self._R @ d)

    def mixed_velocity(self, rate: tuple[bool, ...], v_wanted: np.ndarray,
                       damping: float) -> list[float]:
        """The solution x of A x = ``v_wanted``, damped least squares, where A takes the
        speed column of Θ (R) for the axes in ``rate`` and the position column (M) for the
        others: the stylus velocity of a position axis, the displacement of a speed axis.
        A float64 (3,) array in, three floats out."""
        key = ("mixed", rate, damping)
        system = self._systems.get(key)
        if system is None:
            A = np.where(np.array(rate, dtype=bool)[None, :], self.R, self.M)
            system = self._systems[key] = DampedSystem(A, damping)
        return system.solve(v_wanted)
