"""The speed function of BPSC (thesis §6.2, eq. 6.5): a smooth, bounded S-curve.

    θ̇s0 = θ̇max · atan( (2π |Δθ| / |Δθmax|)^c / b ) / (π/2) · sgn(Δθ),   c = log b / log a

with b = 500, a = 3.10 (so c = 5.4928). This is the reading of the printed brackets that
gives the S-curve the text describes (erratum E7, ``docs/thesis-errata.md``): write
x = 2π |Δθ|/|Δθmax| (the displacement in units of Δθmax/2π); then

- f(0) = 0, f is odd, strictly increasing in |Δθ|, and |f| < θ̇max for every Δθ
  (atan < π/2);
- it is flat at 0 (f ∝ |Δθ|^c, c > 1: a small tremor of the stylus does not move the base);
- x^c / b = 1 at x = b^(1/c) = a: the curve passes half speed at |Δθ| = a/2π·Δθmax =
  0.493·Δθmax, which is what a and b are for;
- at |Δθ| = Δθmax it reaches atan((2π)^c/b)/(π/2) = 98.69 % of θ̇max: "the function does
  not reach its maximum velocity but gets very close" (99.97 % at 2·Δθmax).

The other readings of the brackets fail (E7): (2π/|Δθmax|)·|Δθ|^c/b depends on the unit
of the angle and gives 0.04 % of θ̇max at Δθmax = 0.5 rad; atan(x)^c/b and atan(x^c)/b
never exceed 1.5 % and 0.2 % of θ̇max.
"""

from __future__ import annotations

import math

import numpy as np

#: the thesis's shape parameters (§6.2)
B = 500.0
A = 3.10


def exponent(b: float = B, a: float = A) -> float:
    """c = log b / log a (eq. 6.5)."""
    return math.log(b) / math.log(a)


class SpeedFunction:
    """f(Δθ) of eq. 6.5 for a given θ̇max (rad/s) and Δθmax (rad). Calls allocate nothing."""

    __slots__ = ("_gain", "_scale", "a", "b", "c", "max_displacement", "max_speed")

    def __init__(self, max_speed: float, max_displacement: float, b: float = B,
                 a: float = A) -> None:
        if not (max_speed > 0 and max_displacement > 0 and b > 1 and a > 1):
            raise ValueError("speed function needs max_speed > 0, max_displacement > 0, "
                             "b > 1, a > 1")
        self.max_speed, self.max_displacement = float(max_speed), float(max_displacement)
        self.b, self.a, self.c = float(b), float(a), exponent(b, a)
        self._scale = 2.0 * math.pi / abs(self.max_displacement)
        self._gain = self.max_speed / (0.5 * math.pi)

    def __call__(self, displacement: float) -> float:
        """θ̇s0 for the master displacement Δθm0 (rad) → rad/s."""
        if displacement == 0.0:
            return 0.0
        x = self._scale * abs(displacement)
        v = self._gain * math.atan(x ** self.c / self.b)
        return v if displacement > 0.0 else -v

    def at_max_displacement(self) -> float:
        """f(Δθmax) / θ̇max (0.9869 for the thesis's a, b)."""
        return math.atan((2.0 * math.pi) ** self.c / self.b) / (0.5 * math.pi)

    def half_speed_displacement(self) -> float:
        """|Δθ| where f = θ̇max / 2: a·Δθmax / 2π."""
        return self.a * self.max_displacement / (2.0 * math.pi)


def figure_6_1(max_speed: float = 1.0, max_displacement: float = 1.0, n: int = 401,
               span: float = 1.5, b: float = B, a: float = A) -> tuple[np.ndarray, np.ndarray]:
    """The curve of the thesis's Figure 6.1: (Δθ, θ̇) on ``n`` points over
    ±span·Δθmax, ready for ``plt.plot(*figure_6_1())``."""
    f = SpeedFunction(max_speed, max_displacement, b, a)
    x = np.linspace(-span * max_displacement, span * max_displacement, n)
    return x, np.array([f(float(v)) for v in x])
