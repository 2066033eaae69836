"""Covering a primitive with spheres: every point lies at least `clearance` inside."""

from __future__ import annotations

import numpy as np
import pytest

from modelctl.errors import ConfigError
from modelctl.safety.covering import cover
from modelctl.safety.geometry import Primitive, find_primitive, primitives


def _points_inside(prim: Primitive, n: int, rng) -> np.ndarray:
    h = prim.half_extents()
    pts = rng.uniform(-h, h, size=(n, 3))
    # the solid's boundary matters most: push half of them onto the bounding box faces
    face = rng.integers(0, 3, n // 2)
    pts[: n // 2][np.arange(n // 2), face] = np.sign(rng.standard_normal(n // 2)) * h[face]
    return pts[prim.contains(pts)]


@pytest.mark.parametrize("radius_over_rho", [1.05, 1.2, 1.6, 3.0])
def test_every_shipped_primitive_is_covered(arm, radius_over_rho):
    rng = np.random.default_rng(0)
    for prim in primitives(arm):
        _, _, rho = prim.axis()
        clearance = 0.002
        radius = rho * radius_over_rho + clearance
        centres, r = cover(prim, radius, clearance, False, "test")
        pts = prim.to_joint(_points_inside(prim, 20000, rng))
        depth = np.min(np.linalg.norm(pts[:, None] - centres[None], axis=2) - r, axis=1)
        assert depth.max() <= -clearance + 1e-12, prim.name


def test_single_sphere_is_the_circumscribed_one(arm):
    prim = find_primitive(arm, "link5/gripper_body", "test")
    centres, r = cover(prim, None, 0.002, True, "test")
    assert r == pytest.approx(np.linalg.norm([0.04, 0.057, 0.041]) + 0.002)
    np.testing.assert_allclose(centres[0], [0.07, 0.0, 0.0])
    with pytest.raises(ConfigError, match="cannot enclose"):
        cover(prim, 0.05, 0.002, True, "test")


def test_too_small_a_radius_is_refused(arm):
    prim = find_primitive(arm, "link3/link3_tube", "test")
    with pytest.raises(ConfigError, match="too small to cover 'link3/link3_tube'"):
        cover(prim, 0.046, 0.002, False, "test")       # rho = 0.045 needs more than 0.047


def test_unknown_geometry_is_named(arm):
    with pytest.raises(ConfigError, match="no collision geometry 'link3/tube'"):
        find_primitive(arm, "link3/tube", "here")
