"""The compiled GJK (modelctl.safety.gjk): its bound against a QP on the same polytopes
(qpsolvers, independent code), never above it; cylinders against their closed form."""

from __future__ import annotations

import math

import numpy as np
import pytest
from hypothesis import example, given, settings
from hypothesis import strategies as st
from qpsolvers import solve_qp
from scipy.spatial.transform import Rotation

from modelctl.safety import gjk
from modelctl.safety.convex import cylinder, hull_vertices, polytope

TOL = 1e-7


def _placements(R: np.ndarray, t: np.ndarray) -> np.ndarray:
    """Joint 0 at the origin, joint 1 at (R, t), rows as the kernels read them."""
    H = np.zeros((2, 12))
    H[0, :9] = np.eye(3).ravel()
    H[1, :9] = R.ravel()
    H[1, 9:] = t
    return H


def _tables(a, b):
    return gjk.pack([a, b], [(0, 1)], [(a.joint, a.centre, a.reach, b.joint, b.centre,
                                        b.reach, 0, 1)])


def _gjk(tables, H, last, direction=None) -> tuple[float, np.ndarray]:
    S = np.zeros((gjk.SCRATCH, 4))
    w = np.array([1.0, 0.3, -0.2]) if direction is None else direction
    d = gjk.piece_distance(H, tables["pieces"], tables["vertices"], tables["adjacency"],
                           last, 0, 1, w, TOL, math.inf, S)
    return d, S[19:21, :3].copy()


def qp_distance(Va: np.ndarray, Vb: np.ndarray) -> float:
    """min |Va^T l - Vb^T m| over convex weights l, m (both in world coordinates)."""
    na, nb = len(Va), len(Vb)
    M = np.hstack([Va.T, -Vb.T])                            # x = [l, m]
    P = M.T @ M + 1e-12 * np.eye(na + nb)
    A = np.zeros((2, na + nb))
    A[0, :na], A[1, na:] = 1.0, 1.0
    x = solve_qp(P, np.zeros(na + nb), A=A, b=np.ones(2), lb=np.zeros(na + nb),
                 solver="proxqp", eps_abs=1e-12, eps_rel=0.0)
    assert x is not None
    return float(np.linalg.norm(M @ x))


def _cloud(rng: np.random.Generator, n: int, scale: float) -> np.ndarray:
    return hull_vertices(rng.normal(size=(n, 3)) * rng.uniform(0.2, 1.0, 3) * scale)


@settings(max_examples=60)
@given(seed=st.integers(0, 2**31 - 1), n=st.sampled_from([5, 12, 40, 120]),
       gap=st.floats(-0.05, 0.3))
def test_polytope_bound_matches_a_qp_and_never_exceeds_it(seed, n, gap):
    rng = np.random.default_rng(seed)
    Va, Vb = _cloud(rng, n, 0.1), _cloud(rng, n, 0.1)
    R = Rotation.random(random_state=seed % 2**32).as_matrix()
    t = rng.normal(size=3)
    t *= (0.2 + gap) / np.linalg.norm(t)
    a, b = polytope(0, Va), polytope(1, Vb)
    tables = _tables(a, b)
    H = _placements(R, t)
    last = np.full(2, -1, dtype=np.int64)
    ref = qp_distance(Va, Vb @ R.T + t)
    for _ in range(2):                     # the second call starts from the kept state
        d, (pa, pb) = _gjk(tables, H, last)
        assert d <= ref + 1e-6               # a lower bound, whatever the iteration did
        assert d == pytest.approx(ref, abs=2e-6)
        if d > 1e-6:                         # witness points: on the hulls, d apart
            assert np.linalg.norm(pb - pa) == pytest.approx(ref, abs=1e-5)
    # a placement far from the last one: the climbs restart from the kept vertices
    H2 = _placements(Rotation.random(random_state=(seed + 1) % 2**32).as_matrix(), t)
    d2, _ = _gjk(tables, H2, last)
    assert d2 == pytest.approx(qp_distance(Va, Vb @ H2[1, :9].reshape(3, 3).T + t), abs=2e-6)


def point_cylinder(x: np.ndarray, centre, axis, half, radius) -> float:
    u = x - centre
    z = abs(float(u @ axis))
    rho = float(np.linalg.norm(u - (u @ axis) * axis))
    return math.hypot(max(rho - radius, 0.0), max(z - half, 0.0))


@settings(max_examples=60)
@given(seed=st.integers(0, 2**31 - 1))
# directions almost along the axis: the support's radial part was rounding noise, partly
# along the axis, and put the point off the cap (the bound then exceeded the distance)
@example(seed=100630942)
@example(seed=130031)
def test_cylinder_against_its_closed_form(seed):
    rng = np.random.default_rng(seed)
    axis = rng.normal(size=3)
    axis /= np.linalg.norm(axis)
    centre, half, radius = rng.normal(size=3) * 0.05, rng.uniform(0.02, 0.2), rng.uniform(
        0.01, 0.1)
    x = rng.normal(size=3) * 0.3
    a, b = cylinder(0, centre, axis, half, radius), polytope(1, np.zeros((1, 3)))
    tables = _tables(a, b)
    d, _ = _gjk(tables, _placements(np.eye(3), x), np.full(2, -1, dtype=np.int64))
    ref = point_cylinder(x, centre, axis, half, radius)
    assert d <= ref + 1e-6
    assert d == pytest.approx(ref, abs=2e-6)


def test_swept_sphere_and_element_broad_phase():
    """A sphere is a vertex swept by its radius; element pairs far apart get their bounding
    spheres' distance, a lower bound, without GJK."""
    box = polytope(0, np.array([[x, y, z] for x in (-0.1, 0.1) for y in (-0.1, 0.1)
                                for z in (-0.1, 0.1)]))
    ball = polytope(1, np.zeros((1, 3)), 0.05)
    tables = _tables(box, ball)
    out, refined = np.zeros((1, 8)), np.zeros(1, dtype=np.int64)
    for x, gjk_runs in ((0.2, True), (1.0, False)):
        H = _placements(np.eye(3), np.array([x, 0.0, 0.0]))
        gjk.pair_distances(H, tables["pieces"], tables["vertices"], tables["adjacency"],
                           tables["pairs"], tables["elements"], np.zeros((1, 3)),
                           np.full(2, -1, dtype=np.int64), 0.0, 0.01, TOL,
                           np.zeros((gjk.SCRATCH, 4)), out, refined)
        exact = x - 0.1 - 0.05
        assert out[0, 0] <= exact + 1e-9
        assert (refined[0] > 0) == gjk_runs
        if gjk_runs:
            assert out[0, 0] == pytest.approx(exact, abs=1e-6)
            np.testing.assert_allclose(out[0, 2:5], [0.1, 0.0, 0.0], atol=1e-6)
            np.testing.assert_allclose(out[0, 5:8], [x - 0.05, 0.0, 0.0], atol=1e-6)
