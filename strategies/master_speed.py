"""A filtered speed estimate of one master joint (the hybrid strategy's switching signal).

v_raw = (θ_n - θ_{n-1}) / dt, then a first-order low-pass with time constant τ:
v ← v + β (v_raw - v), β = 1 - exp(-dt/τ). The Omni's gimbal potentiometers and the
encoders' quantisation (about 4e-4 rad) make the raw difference noisy at 100 Hz
(4e-4 rad / 0.01 s = 0.04 rad/s per count); τ = 0.05 s keeps a count's step under
0.01 rad/s while following a deliberate swing within a few cycles. The same reading twice
(a master that has not updated) counts as zero speed for that cycle; a non-finite reading
is skipped.
"""

from __future__ import annotations

import math


class FilteredSpeed:
    """Low-passed |dθ/dt| of one joint; :meth:`reset` at engage, :meth:`step` per cycle."""

    __slots__ = ("_beta", "_dt", "_last", "_v", "tau")

    def __init__(self, tau: float) -> None:
        if not tau > 0.0:
            raise ValueError("the speed filter's time constant must be positive")
        self.tau = float(tau)
        self._last = 0.0
        self._v = 0.0
        self._dt = -1.0
        self._beta = 1.0

    def reset(self, theta: float) -> None:
        self._last, self._v = float(theta), 0.0

    def step(self, theta: float, dt: float) -> float:
        """Update with the new reading ``theta`` after ``dt`` s; returns the filtered |speed|."""
        if not (dt > 0.0 and math.isfinite(theta)):   # a bad reading: keep the estimate
            return abs(self._v)
        if dt != self._dt:                     # recomputed only when the cycle time changes
            self._dt, self._beta = dt, -math.expm1(-dt / self.tau)
        raw = (float(theta) - self._last) / dt
        self._last = float(theta)
        self._v += self._beta * (raw - self._v)
        return abs(self._v)

    @property
    def value(self) -> float:
        """The filtered speed (signed), rad/s."""
        return self._v
