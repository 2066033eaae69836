"""Cover a collision primitive with spheres on its axis (thesis §8.2, eq. 8.1).

A solid of half length L/2 whose every cross-section lies within radius rho of its axis
is enclosed by spheres of radius r centred on the axis when (with r' = r - clearance and
h = sqrt(r'^2 - rho^2)):

- the end spheres sit h inside the ends (the end face is then within r' of them), and
- neighbouring centres are at most 2h apart (a point between two centres at radius rho
  is then within sqrt(h^2 + rho^2) = r' of the nearer one).

So the span L - 2h between the end centres is cut into s_n = ceil((L - 2h) / 2h) equal
segments of length l = (L - 2h) / s_n, the l_3 = |a_3| / s_n of eq. 8.1, giving s_n + 1
spheres; every point of the solid then lies at least ``clearance`` inside a sphere. A
short solid (L <= 2h) gets one sphere at its centre. ``single`` puts one sphere around
the whole primitive (the thesis's tool box). :mod:`.enclosure` checks the result
independently.
"""

from __future__ import annotations

import math

import numpy as np

from modelctl.errors import ConfigError
from modelctl.safety.geometry import Primitive


def cover(prim: Primitive, radius: float | None, clearance: float, single: bool,
          where: str) -> tuple[np.ndarray, float]:
    """Sphere centres (K, 3) in the joint frame of ``prim`` and their common radius."""
    centre = prim.translation
    if single:
        need = prim.circumradius() + clearance
        if radius is None:
            radius = need
        elif radius < need - 1e-12:
            raise ConfigError(f"{where}: radius {radius} m cannot enclose '{prim.name}' with "
                              f"one sphere; it needs at least {need:.4f} m")
        return centre[None, :].copy(), float(radius)
    assert radius is not None
    axis, half_length, rho = prim.axis()
    reach = radius - clearance
    if reach <= rho:
        raise ConfigError(f"{where}: radius {radius} m is too small to cover '{prim.name}' "
                          f"(its cross-section reaches {rho:.4f} m from the axis; the radius "
                          f"must exceed {rho + clearance:.4f} m)")
    h = math.sqrt(reach * reach - rho * rho)
    span = 2.0 * half_length - 2.0 * h
    if span <= 0.0:
        t = np.zeros(1)
    else:
        segments = math.ceil(span / (2.0 * h) - 1e-12)        # s_n
        t = np.linspace(-half_length + h, half_length - h, segments + 1)  # spacing l (8.1)
    local = t[:, None] * axis[None, :]
    return prim.to_joint(local), float(radius)
