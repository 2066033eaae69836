"""Convex pieces (modelctl.safety.convex): the split keeps every triangle inside a piece,
tightens a non-convex mesh, is replayed exactly from its stored cuts, and leaves a convex
mesh one hull."""

from __future__ import annotations

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st
from scipy.spatial import ConvexHull

from modelctl.safety.convex import (
    apply_cuts,
    clip,
    fit_pieces,
    is_convex,
    mesh_pieces,
    mesh_volume,
    refine_triangles,
)
from modelctl.safety.surfaces import Surface


def box_triangles(lo, hi) -> np.ndarray:
    lo, hi = np.asarray(lo, float), np.asarray(hi, float)
    hull = ConvexHull(np.array([[x, y, z] for x in (lo[0], hi[0]) for y in (lo[1], hi[1])
                                for z in (lo[2], hi[2])]))
    tris = hull.points[hull.simplices]
    # outward orientation (for the signed volume): flip faces whose normal points in
    c = tris.mean(axis=(0, 1))
    n = np.cross(tris[:, 1] - tris[:, 0], tris[:, 2] - tris[:, 0])
    flip = np.einsum("ij,ij->i", n, tris.mean(axis=1) - c) < 0
    tris[flip] = tris[flip][:, ::-1]
    return tris


def l_shape() -> np.ndarray:
    """An L-shaped solid: the surfaces of two overlapping boxes."""
    return np.concatenate([box_triangles((0, 0, 0), (0.3, 0.05, 0.05)),
                           box_triangles((0, 0, 0), (0.05, 0.3, 0.05))])


def _area(tris: np.ndarray) -> float:
    return float(np.linalg.norm(np.cross(tris[:, 1] - tris[:, 0], tris[:, 2] - tris[:, 0]),
                                axis=1).sum() / 2)


def _surface(tris: np.ndarray) -> Surface:
    return Surface("link/0", "link", 1, 0, "mesh", tris)


def test_volume_and_convexity():
    cube = box_triangles((0, 0, 0), (1, 2, 3))
    assert mesh_volume(cube) == pytest.approx(6.0)
    assert is_convex(cube)
    assert is_convex(l_shape()[:12]) and not is_convex(l_shape())   # one box alone: convex


@settings(max_examples=40)
@given(seed=st.integers(0, 2**31 - 1), edge=st.floats(0.02, 0.5))
def test_refine_and_clip_keep_the_surface(seed, edge):
    rng = np.random.default_rng(seed)
    tris = rng.normal(size=(6, 3, 3))
    fine = refine_triangles(tris, edge)
    lengths = np.linalg.norm(fine - np.roll(fine, 1, axis=1), axis=2)
    assert lengths.max() <= edge + 1e-12
    assert _area(fine) == pytest.approx(_area(tris), rel=1e-9)
    n = rng.normal(size=3)
    n /= np.linalg.norm(n)
    o = float(rng.normal() * 0.3)
    low, high = clip(fine, n, o)
    assert _area(low) + _area(high) == pytest.approx(_area(fine), rel=1e-9)
    assert (low @ n).max(initial=-np.inf) <= o + 1e-9
    assert (high @ n).min(initial=np.inf) >= o - 1e-9


def inside_some(points: np.ndarray, pieces) -> np.ndarray:
    """Whether each point lies inside one of the pieces (scipy's hull planes)."""
    inside = np.zeros(len(points), dtype=bool)
    for p in pieces:
        eq = ConvexHull(p.vertices).equations
        inside |= (points @ eq[:, :3].T + eq[:, 3]).max(axis=1) <= 1e-9
    return inside


def test_split_of_a_non_convex_mesh():
    tris = l_shape()
    one = fit_pieces(_surface(tris), max_pieces=1)
    split = fit_pieces(_surface(tris))
    assert len(one.pieces) == 1 and len(split.pieces) > 1 and split.cuts
    hull_volume = sum(ConvexHull(p.vertices).volume for p in split.pieces)
    # the L's hull is 0.3 x 0.3 / 2 x 0.05 at least; its pieces add up to far less
    assert hull_volume < 0.5 * ConvexHull(one.pieces[0].vertices).volume
    rng = np.random.default_rng(1)
    w = rng.dirichlet(np.ones(3), size=(20, len(tris)))
    points = np.einsum("ntk,tkx->ntx", w, tris).reshape(-1, 3)
    assert inside_some(np.vstack([points, tris.reshape(-1, 3)]), split.pieces).all()
    # replayed from the stored cuts and refinement: the same pieces
    again = mesh_pieces(_surface(tris), split.cuts, split.edge)
    assert len(again.pieces) == len(split.pieces)
    for p, q in zip(split.pieces, again.pieces, strict=True):
        np.testing.assert_allclose(np.sort(p.vertices, axis=0), np.sort(q.vertices, axis=0))


def test_convex_mesh_is_one_hull_and_bad_cuts_are_refused():
    cube = box_triangles((0, 0, 0), (0.1, 0.1, 0.1))
    assert len(fit_pieces(_surface(cube)).pieces) == 1
    with pytest.raises(ValueError, match="only 1 pieces exist"):
        apply_cuts(cube, [(3, 1.0, 0.0, 0.0, 0.05)])
