"""Input smoothing (thesis §7): the exponentially weighted moving average per joint.

The thesis filters each commanded joint with the discrete low-pass filter (eq. 7.1)

    y_{n+1} = (1 - α) y_n + α x,

written in matrix form for the five joints (eq. 7.2, 7.3)

    q_{n+1} = A q_n + B û,   B = diag(α1, α2, 0, α4, α5),   A = diag(1-α1, 1-α2, 0, 1-α4, 1-α5),

with û the strategy's command (q of eq. 6.2) and α = (0.02, 0.05, —, 0.05, 0.05).

Eq. 7.2 is eq. 7.1 per joint exactly when A = I - B. As printed, joint 3 breaks that:
A33 = B33 = 0 gives q3_{n+1} = 0 whatever q3_n and û3 are, i.e. no filter at all but a
forced zero. That is what the thesis meant only because its strategy sends û3 = 0 (joint 3
"not in operation", eq. 6.3). Here every joint is an EWMA (A = I - B always) and joint 3
gets α3 = 1, a pass-through: q3 = û3. With the thesis's strategies that is 0 (or the
value joint 3 had when the operator engaged, which the clutched strategies hold), so the
behaviour is the thesis's, but a strategy that does drive joint 3 is not silently
overridden, and a joint 3 that is not at 0 when the operator engages does not jump to 0
(which α3 = 0 would also avoid, by freezing it instead). ``docs/thesis-errata.md`` (Notes).

Lag at the loop rate (dt = 0.01 s, 100 Hz), exactly for the discrete filter:

- step input: y_n = 1 - (1-α)^n. Time constant (63 %) τ = -dt / ln(1-α) (≈ dt/α):
  α = 0.02 → 0.495 s, α = 0.05 → 0.195 s. 95 % after ln 0.05 / ln(1-α) cycles:
  α = 0.02 → 1.48 s, α = 0.05 → 0.58 s.
- ramp input x_n = v·n·dt (the filter sees the new input in the cycle it is computed):
  steady-state error x_n - y_n = v·dt·(1-α)/α, a time lag of dt·(1-α)/α:
  α = 0.02 → 0.49 s, α = 0.05 → 0.19 s.

α is per cycle: at another loop rate the same α gives another time constant
(τ ≈ dt/α); to keep the thesis's feel at a rate 1/dt', use α' = 1 - (1-α)^(dt'/dt).

The state is kept across cycles; :meth:`EWMA.reset` puts it at the configuration the arm
holds when the operator engages, so that the first smoothed command is that
configuration and nothing jumps. :meth:`EWMA.step` works in place and allocates nothing.
"""

from __future__ import annotations

import math
from collections.abc import Mapping, Sequence
from pathlib import Path
from typing import Any

import numpy as np

from modelctl.errors import ConfigError

#: the thesis's α per joint (§7); joint 3 (no α in the thesis) passes through.
THESIS_ALPHA: tuple[float, ...] = (0.02, 0.05, 1.0, 0.05, 0.05)


class EWMA:
    """``q_{n+1} = (1-α) q_n + α û`` per joint (eq. 7.1, in the matrix form of eq. 7.2).

    ``alpha``: one value in (0, 1] per joint (1 = pass-through). Call :meth:`reset` with
    the configuration the arm holds at engage, then :meth:`step` (or call the object)
    once per cycle with the strategy's command; it returns its internal state array,
    overwritten by the next call (copy what you keep).
    """

    __slots__ = ("_alpha", "_keep", "_q", "_ready", "_tmp")

    def __init__(self, alpha: Sequence[float]) -> None:
        a = np.array(alpha, dtype=float)
        if a.ndim != 1 or a.size == 0 or not np.all(np.isfinite(a)) or np.any(a <= 0.0) \
                or np.any(a > 1.0):
            raise ValueError(f"alpha must be one value in (0, 1] per joint, got {alpha!r}")
        self._alpha = a
        self._keep = 1.0 - a
        self._q = np.zeros_like(a)
        self._tmp = np.zeros_like(a)
        self._ready = False

    @classmethod
    def from_settings(cls, table: Mapping[str, Any], nv: int, where: str | Path = "settings",
                      ) -> EWMA:
        """From the ``[smoothing]`` table of the teleoperation settings (``alpha = [...]``,
        one value per joint; default :data:`THESIS_ALPHA` for a 5-joint arm). Errors are
        one :class:`ConfigError` line naming the file, section and key."""
        extra = sorted(set(table) - {"alpha"})
        if extra:
            raise ConfigError(f"{where}: [smoothing] has unknown key(s) {', '.join(extra)}; "
                              "known: alpha")
        if "alpha" not in table:
            if nv != len(THESIS_ALPHA):
                raise ConfigError(f"{where}: [smoothing] alpha is missing; the arm has {nv} "
                                  f"joints, give alpha = [{nv} values in (0, 1]]")
            return cls(THESIS_ALPHA)
        value = table["alpha"]
        ok = (isinstance(value, list) and len(value) == nv
              and all(isinstance(v, int | float) and not isinstance(v, bool)
                      and math.isfinite(v) and 0.0 < v <= 1.0 for v in value))
        if not ok:
            raise ConfigError(f"{where}: [smoothing] alpha = {value!r} must be a list of {nv} "
                              "numbers in (0, 1] (one per joint; 1 = no smoothing)")
        return cls([float(v) for v in value])

    @property
    def alpha(self) -> np.ndarray:
        return self._alpha.copy()

    @property
    def state(self) -> np.ndarray:
        """The last smoothed configuration q_n (the internal array; do not modify)."""
        return self._q

    def reset(self, q: np.ndarray) -> None:
        """Start from ``q`` (the configuration the arm holds when the operator engages)."""
        np.copyto(self._q, q)
        self._ready = True

    def step(self, u_hat: np.ndarray) -> np.ndarray:
        """One cycle of eq. 7.2: q ← (1-α)·q + α·û, in place; returns q."""
        if not self._ready:
            raise RuntimeError("EWMA.step() before reset(): reset with the arm's "
                               "configuration when the operator engages")
        np.multiply(self._keep, self._q, out=self._q)
        np.multiply(self._alpha, u_hat, out=self._tmp)
        np.add(self._q, self._tmp, out=self._q)
        return self._q

    __call__ = step


def step_time_constant(alpha: float, dt: float) -> float:
    """Time to 63 % of a step for the discrete EWMA: -dt / ln(1-α) (0 for α = 1)."""
    return 0.0 if alpha >= 1.0 else -dt / math.log1p(-alpha)


def step_settling_time(alpha: float, dt: float, fraction: float = 0.95) -> float:
    """Time until the step response reaches ``fraction``: dt·ln(1-fraction)/ln(1-α)."""
    return 0.0 if alpha >= 1.0 else dt * math.log1p(-fraction) / math.log1p(-alpha)


def ramp_lag(alpha: float, dt: float) -> float:
    """Steady-state time lag behind a ramp input: dt·(1-α)/α."""
    return dt * (1.0 - alpha) / alpha
