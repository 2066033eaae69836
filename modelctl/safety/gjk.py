"""Compiled distance between convex pieces (GJK, Gilbert-Johnson-Keerthi), as a lower bound.

The exact-pair rule (:mod:`.rules.exact_pairs`) checks link pairs on convex pieces of their
collision geometry (:mod:`.convex`): a polytope (its vertices, optionally swept by a sphere
of radius ``radius``: a sphere is one vertex swept) or a cylinder. Each piece is fixed to a
joint; its support point in a world direction d is found in the joint's frame (R^T d) and
placed by the joint's placement (rotation row-major in columns 0-8, origin in 9-11, as
:class:`~.state.SafetyState` keeps them). A polytope's support vertex is found by climbing
its hull's edges from the last one (on a convex polytope a vertex no neighbour improves on
is the farthest one), so a call costs a few dot products, not one per vertex.

GJK walks the Minkowski difference D = A - B: each step asks for w, the point of D that
minimises v . x for the current closest point v of the simplex, and moves the simplex
towards the origin. Two bounds come with every step:

- upper: |v|, the distance of a point of D;
- lower: v . w / |v| = min over D of (v / |v|) . x <= |x| for every x of D.

The lower bound holds whatever the iteration does (it needs only the support points to be
exact), so the returned value, the best lower bound (at least 0), is never more than the
true distance: a step that stalls or a degenerate simplex can only make it smaller. GJK
stops when the bounds are within ``tol``, or when the origin lies in the simplex
(intersection: 0). Before any GJK, the pieces' bounding spheres give a lower bound; pairs
whose spheres are at least ``cutoff`` apart are not refined.

The tables (built once by the rule, :func:`pack`; ints stored as floats as in
:mod:`.kernels`, whose argument-count argument applies here too):

- ``pieces`` (Np, 17): joint (0), kind (1), first vertex (2), vertex count (3), sweep radius
  (4), bounding sphere centre (5-7) and radius (8, sweep included), cylinder centre (9-11),
  unit axis (12-14), half length (15), radius (16), all in the joint's frame;
- ``vertices`` (V, 3) and ``adjacency`` (V + 1 + E): CSR offsets then each vertex's hull
  neighbours (global vertex indices);
- ``pairs`` (P, 2): the two pieces of every piece pair;
- ``elements`` (E, 12): per element pair, joint (0), bounding centre (1-3), radius (4) of
  element a, the same of element b (5-9), its first and end piece pair (10, 11);
- state the calls keep: ``warm`` (P, 3) the last GJK direction of each piece pair, ``last``
  (Np,) each polytope's last support vertex;
- ``out`` (E, 8): distance bound (0), margin (1), closest points a (2-4) and b (5-7).
"""

from __future__ import annotations

import math

import numpy as np
from numba import njit

from modelctl.safety.kernels import forward

#: piece kinds
POLYTOPE = 0
CYLINDER = 1
#: columns of the piece table
PIECE_COLUMNS = 17
#: GJK iterations at most (a polytope pair converges in far fewer)
MAX_ITERATIONS = 64
#: polytopes with at most this many vertices are scanned, not climbed
SCAN = 12
#: rows of the work space the kernels share (:func:`piece_distance`)
SCRATCH = 21


@njit(cache=True, nogil=True, inline="always")
def _world(H, j, x0, x1, x2, out, row):  # pragma: no cover - compiled
    """out[row, 0:3] = the joint j's placement applied to x."""
    out[row, 0] = H[j, 0] * x0 + H[j, 1] * x1 + H[j, 2] * x2 + H[j, 9]
    out[row, 1] = H[j, 3] * x0 + H[j, 4] * x1 + H[j, 5] * x2 + H[j, 10]
    out[row, 2] = H[j, 6] * x0 + H[j, 7] * x1 + H[j, 8] * x2 + H[j, 11]


@njit(cache=True, nogil=True, inline="always")
def _support(H, pieces, vertices, adjacency, last, p, dx, dy, dz, out, row
             ):  # pragma: no cover - compiled
    """The world point of piece p's core farthest along the world direction d, into
    out[row, 0:3]."""
    j = int(pieces[p, 0])
    # the direction in the joint frame: R^T d
    lx = H[j, 0] * dx + H[j, 3] * dy + H[j, 6] * dz
    ly = H[j, 1] * dx + H[j, 4] * dy + H[j, 7] * dz
    lz = H[j, 2] * dx + H[j, 5] * dy + H[j, 8] * dz
    if pieces[p, 1] == POLYTOPE:
        start, count = int(pieces[p, 2]), int(pieces[p, 3])
        if count <= SCAN:
            k = start
            best = -math.inf
            for i in range(start, start + count):
                s = vertices[i, 0] * lx + vertices[i, 1] * ly + vertices[i, 2] * lz
                if s > best:
                    best = s
                    k = i
        else:
            k = last[p]
            if k < start or k >= start + count:
                k = start
            best = vertices[k, 0] * lx + vertices[k, 1] * ly + vertices[k, 2] * lz
            moved = True
            while moved:
                moved = False
                for e in range(adjacency[k], adjacency[k + 1]):
                    i = adjacency[e]
                    s = vertices[i, 0] * lx + vertices[i, 1] * ly + vertices[i, 2] * lz
                    if s > best:
                        best = s
                        k = i
                        moved = True
            last[p] = k
        _world(H, j, vertices[k, 0], vertices[k, 1], vertices[k, 2], out, row)
        return
    cx, cy, cz = pieces[p, 9], pieces[p, 10], pieces[p, 11]
    ax, ay, az, h, r = pieces[p, 12], pieces[p, 13], pieces[p, 14], pieces[p, 15], pieces[p, 16]
    along = ax * lx + ay * ly + az * lz
    sgn = 1.0 if along >= 0.0 else -1.0
    px, py, pz = lx - along * ax, ly - along * ay, lz - along * az
    # once more: the first pass leaves rounding noise along the axis, which is most of p
    # when d is almost along the axis, and would move the point off the cap (the support
    # must be exact for the lower bound to hold)
    along2 = px * ax + py * ay + pz * az
    px, py, pz = px - along2 * ax, py - along2 * ay, pz - along2 * az
    norm = math.sqrt(px * px + py * py + pz * pz)
    full = math.sqrt(lx * lx + ly * ly + lz * lz)
    # d along the axis to rounding: the cap's centre (off the support by r * 1e-12 at most)
    scale = r / norm if norm > 1e-12 * full else 0.0
    _world(H, j, cx + sgn * h * ax + scale * px, cy + sgn * h * ay + scale * py,
           cz + sgn * h * az + scale * pz, out, row)


@njit(cache=True, nogil=True, inline="always")
def _segment(W, i, k, lam, r):  # pragma: no cover - compiled
    """Weights (into lam[r, i], lam[r, k]) of the point of segment W[i] W[k] closest to
    the origin."""
    ex, ey, ez = W[k, 0] - W[i, 0], W[k, 1] - W[i, 1], W[k, 2] - W[i, 2]
    ee = ex * ex + ey * ey + ez * ez
    t = 0.0
    if ee > 0.0:
        t = -(W[i, 0] * ex + W[i, 1] * ey + W[i, 2] * ez) / ee
        t = min(1.0, max(0.0, t))
    lam[r, i] = 1.0 - t
    lam[r, k] = t


@njit(cache=True, nogil=True, inline="always")
def _triangle(W, ia, ib, ic, lam, r):  # pragma: no cover - compiled
    """Weights (into lam[r]) of the point of triangle W[ia] W[ib] W[ic] closest to the
    origin (the Voronoi regions of its vertices, edges and face)."""
    a0, a1, a2 = W[ia, 0], W[ia, 1], W[ia, 2]
    b0, b1, b2 = W[ib, 0], W[ib, 1], W[ib, 2]
    c0, c1, c2 = W[ic, 0], W[ic, 1], W[ic, 2]
    abx, aby, abz = b0 - a0, b1 - a1, b2 - a2
    acx, acy, acz = c0 - a0, c1 - a1, c2 - a2
    d1 = -(abx * a0 + aby * a1 + abz * a2)
    d2 = -(acx * a0 + acy * a1 + acz * a2)
    if d1 <= 0.0 and d2 <= 0.0:
        lam[r, ia] = 1.0
        return
    d3 = -(abx * b0 + aby * b1 + abz * b2)
    d4 = -(acx * b0 + acy * b1 + acz * b2)
    if d3 >= 0.0 and d4 <= d3:
        lam[r, ib] = 1.0
        return
    vc = d1 * d4 - d3 * d2
    if vc <= 0.0 and d1 >= 0.0 and d3 <= 0.0:
        t = d1 / (d1 - d3)
        lam[r, ia] = 1.0 - t
        lam[r, ib] = t
        return
    d5 = -(abx * c0 + aby * c1 + abz * c2)
    d6 = -(acx * c0 + acy * c1 + acz * c2)
    if d6 >= 0.0 and d5 <= d6:
        lam[r, ic] = 1.0
        return
    vb = d5 * d2 - d1 * d6
    if vb <= 0.0 and d2 >= 0.0 and d6 <= 0.0:
        t = d2 / (d2 - d6)
        lam[r, ia] = 1.0 - t
        lam[r, ic] = t
        return
    va = d3 * d6 - d5 * d4
    if va <= 0.0 and d4 - d3 >= 0.0 and d5 - d6 >= 0.0:
        t = (d4 - d3) / ((d4 - d3) + (d5 - d6))
        lam[r, ib] = 1.0 - t
        lam[r, ic] = t
        return
    s = va + vb + vc
    if not s > 0.0:               # degenerate (collinear): the best edge
        best = math.inf
        bi, bk, bt = ia, ib, 0.0
        for e in range(3):
            i, k = (ia, ib) if e == 0 else ((ia, ic) if e == 1 else (ib, ic))
            ex, ey, ez = W[k, 0] - W[i, 0], W[k, 1] - W[i, 1], W[k, 2] - W[i, 2]
            ee = ex * ex + ey * ey + ez * ez
            t = 0.0
            if ee > 0.0:
                t = min(1.0, max(0.0, -(W[i, 0] * ex + W[i, 1] * ey + W[i, 2] * ez) / ee))
            x0, x1, x2 = W[i, 0] + t * ex, W[i, 1] + t * ey, W[i, 2] + t * ez
            n = x0 * x0 + x1 * x1 + x2 * x2
            if n < best:
                best, bi, bk, bt = n, i, k, t
        lam[r, bi] = 1.0 - bt
        lam[r, bk] = bt
        return
    lam[r, ib] = vb / s
    lam[r, ic] = vc / s
    lam[r, ia] = 1.0 - lam[r, ib] - lam[r, ic]


@njit(cache=True, nogil=True, inline="always")
def _closest(W, n, lam):  # pragma: no cover - compiled
    """Weights (lam[12, :n]) of the point of the simplex W[:n] closest to the origin
    (lam[13] is work space); False when the origin lies inside the tetrahedron W[:4]
    (intersection)."""
    for i in range(4):
        lam[12, i] = 0.0
    if n == 1:
        lam[12, 0] = 1.0
        return True
    if n == 2:
        _segment(W, 0, 1, lam, 12)
        return True
    if n == 3:
        _triangle(W, 0, 1, 2, lam, 12)
        return True
    best = math.inf
    outside = False
    for f in range(4):
        # face (a, b, c), opposite vertex d
        a, b, c, d = ((0, 1, 2, 3) if f == 0 else (0, 1, 3, 2) if f == 1
                      else (0, 2, 3, 1) if f == 2 else (1, 2, 3, 0))
        abx, aby, abz = W[b, 0] - W[a, 0], W[b, 1] - W[a, 1], W[b, 2] - W[a, 2]
        acx, acy, acz = W[c, 0] - W[a, 0], W[c, 1] - W[a, 1], W[c, 2] - W[a, 2]
        nx = aby * acz - abz * acy
        ny = abz * acx - abx * acz
        nz = abx * acy - aby * acx
        s_origin = -(nx * W[a, 0] + ny * W[a, 1] + nz * W[a, 2])
        s_other = nx * (W[d, 0] - W[a, 0]) + ny * (W[d, 1] - W[a, 1]) + nz * (W[d, 2] - W[a, 2])
        # the origin beyond this face (or a flat tetrahedron): the closest point may lie on it
        if s_origin * s_other < 0.0 or s_other == 0.0:
            outside = True
            for i in range(4):
                lam[13, i] = 0.0
            _triangle(W, a, b, c, lam, 13)
            x0 = x1 = x2 = 0.0
            for i in range(4):
                x0 += lam[13, i] * W[i, 0]
                x1 += lam[13, i] * W[i, 1]
                x2 += lam[13, i] * W[i, 2]
            m = x0 * x0 + x1 * x1 + x2 * x2
            if m < best:
                best = m
                for i in range(4):
                    lam[12, i] = lam[13, i]
    return outside


@njit(cache=True, nogil=True)
def piece_distance(H, pieces, vertices, adjacency, last, a, b, direction, tol, far, S
                   ):  # pragma: no cover - compiled
    """A lower bound (>= 0) on the distance between the cores of pieces a and b, GJK
    started from ``direction`` (any nonzero vector; a good guess saves iterations),
    which is overwritten with the last v (the next call's start). The bound is within
    ``tol`` of the distance, or at least ``far`` (GJK stops as soon as it proves that).

    ``S`` (SCRATCH, 4) is the work space: the simplex W (rows 0-3), its points on A (4-7)
    and on B (8-11), weights (12, 13), the support points (14, 15), and out: the closest
    points found on A and B (world) in rows 19 and 20, the iterations run in S[16, 0]."""
    vx, vy, vz = direction[0], direction[1], direction[2]
    if vx * vx + vy * vy + vz * vz < 1e-24:
        vx, vy, vz = 1.0, 0.0, 0.0
    _support(H, pieces, vertices, adjacency, last, a, -vx, -vy, -vz, S, 14)
    _support(H, pieces, vertices, adjacency, last, b, vx, vy, vz, S, 15)
    for c in range(3):
        S[4, c] = S[14, c]
        S[8, c] = S[15, c]
        S[0, c] = S[14, c] - S[15, c]
    vx, vy, vz = S[0, 0], S[0, 1], S[0, 2]
    n = 1
    S[12, 0] = 1.0
    lower = 0.0
    intersect = False
    S[16, 0] = 1.0
    for _ in range(MAX_ITERATIONS):
        S[16, 0] += 1.0
        vv = math.sqrt(vx * vx + vy * vy + vz * vz)
        if vv < 1e-12:
            intersect = True
            break
        _support(H, pieces, vertices, adjacency, last, a, -vx, -vy, -vz, S, 14)
        _support(H, pieces, vertices, adjacency, last, b, vx, vy, vz, S, 15)
        wx, wy, wz = S[14, 0] - S[15, 0], S[14, 1] - S[15, 1], S[14, 2] - S[15, 2]
        lb = (vx * wx + vy * wy + vz * wz) / vv
        if lb > lower:
            lower = lb
        if vv - lower <= tol or lower >= far:
            break
        duplicate = False
        for i in range(n):
            if abs(S[i, 0] - wx) + abs(S[i, 1] - wy) + abs(S[i, 2] - wz) < 1e-14:
                duplicate = True
        if duplicate:
            break
        S[n, 0], S[n, 1], S[n, 2] = wx, wy, wz
        for c in range(3):
            S[4 + n, c] = S[14, c]
            S[8 + n, c] = S[15, c]
        n += 1
        if not _closest(S, n, S):
            intersect = True
            break
        m = 0                               # keep the vertices that carry weight
        for i in range(n):
            if S[12, i] > 0.0:
                for c in range(3):
                    S[m, c] = S[i, c]
                    S[4 + m, c] = S[4 + i, c]
                    S[8 + m, c] = S[8 + i, c]
                S[12, m] = S[12, i]
                m += 1
        n = m
        vx = vy = vz = 0.0
        for i in range(n):
            vx += S[12, i] * S[i, 0]
            vy += S[12, i] * S[i, 1]
            vz += S[12, i] * S[i, 2]
    for c in range(3):
        S[19, c] = 0.0
        S[20, c] = 0.0
        for i in range(n):
            S[19, c] += S[12, i] * S[4 + i, c]
            S[20, c] += S[12, i] * S[8 + i, c]
    direction[0], direction[1], direction[2] = vx, vy, vz
    if intersect:
        return 0.0
    return max(lower, 0.0)


@njit(cache=True, nogil=True, inline="always")
def _sphere_witness(S, dist, ra, rb, out, e):  # pragma: no cover - compiled
    """out[e, 2:8]: the points of the spheres centred at S[17], S[18] on their line."""
    for i in range(3):
        u = (S[18, i] - S[17, i]) / dist if dist > 1e-12 else 0.0
        out[e, 2 + i] = S[17, i] + ra * u
        out[e, 5 + i] = S[18, i] - rb * u


@njit(cache=True, nogil=True)
def pair_distances(H, pieces, vertices, adjacency, pairs, elements, warm, last, limit,
                   cutoff, tol, S, out, refined):  # pragma: no cover - compiled
    """Per element pair e: a lower bound on the distance between its two elements (m;
    <= 0: touching or penetrating) into out[e, 0], the margin (bound - ``limit``) into
    out[e, 1], the closest points found (world) into out[e, 2:8]. Returns the pair with
    the smallest margin
    (-1 without pairs). ``S`` is the work space of :func:`piece_distance`. ``refined[e]``
    counts the GJK iterations the pair took (support-point pairs asked for: the work).

    An element pair whose bounding spheres are at least ``cutoff`` apart gets that sphere
    distance (a lower bound) and no GJK; likewise a piece pair, which is also skipped
    when its sphere distance cannot lower the pair's bound found so far."""
    worst, worst_margin = -1, math.inf
    for e in range(elements.shape[0]):
        _world(H, int(elements[e, 0]), elements[e, 1], elements[e, 2], elements[e, 3], S, 17)
        _world(H, int(elements[e, 5]), elements[e, 6], elements[e, 7], elements[e, 8], S, 18)
        dx, dy, dz = S[18, 0] - S[17, 0], S[18, 1] - S[17, 1], S[18, 2] - S[17, 2]
        dist = math.sqrt(dx * dx + dy * dy + dz * dz)
        best = dist - elements[e, 4] - elements[e, 9]
        refined[e] = 0
        if best >= cutoff:
            _sphere_witness(S, dist, elements[e, 4], elements[e, 9], out, e)
        else:
            best = math.inf
            for k in range(int(elements[e, 10]), int(elements[e, 11])):
                a, b = pairs[k, 0], pairs[k, 1]
                _world(H, int(pieces[a, 0]), pieces[a, 5], pieces[a, 6], pieces[a, 7], S, 17)
                _world(H, int(pieces[b, 0]), pieces[b, 5], pieces[b, 6], pieces[b, 7], S, 18)
                dx, dy, dz = S[18, 0] - S[17, 0], S[18, 1] - S[17, 1], S[18, 2] - S[17, 2]
                dist = math.sqrt(dx * dx + dy * dy + dz * dz)
                bound = dist - pieces[a, 8] - pieces[b, 8]
                if bound >= best:
                    continue
                if bound >= cutoff:
                    best = bound
                    _sphere_witness(S, dist, pieces[a, 8], pieces[b, 8], out, e)
                    continue
                w = warm[k]
                if w[0] == 0.0 and w[1] == 0.0 and w[2] == 0.0:
                    w[0], w[1], w[2] = -dx, -dy, -dz
                # GJK may stop once the cores are proven farther apart than the cutoff
                far = min(best, cutoff) + pieces[a, 4] + pieces[b, 4]
                d = piece_distance(H, pieces, vertices, adjacency, last, a, b, w, tol, far, S)
                refined[e] += int(S[16, 0])
                ra, rb = pieces[a, 4], pieces[b, 4]
                d -= ra + rb
                if d < best:
                    best = d
                    # the cores' closest points (S[19], S[20]) moved out by the sweep radii
                    ux, uy, uz = S[20, 0] - S[19, 0], S[20, 1] - S[19, 1], S[20, 2] - S[19, 2]
                    u = math.sqrt(ux * ux + uy * uy + uz * uz)
                    if u <= 1e-12:
                        ux, uy, uz, u = dx, dy, dz, max(dist, 1e-300)
                    out[e, 2] = S[19, 0] + ra * ux / u
                    out[e, 3] = S[19, 1] + ra * uy / u
                    out[e, 4] = S[19, 2] + ra * uz / u
                    out[e, 5] = S[20, 0] - rb * ux / u
                    out[e, 6] = S[20, 1] - rb * uy / u
                    out[e, 7] = S[20, 2] - rb * uz / u
        out[e, 0] = best
        out[e, 1] = best - limit
        if out[e, 1] < worst_margin:
            worst, worst_margin = e, out[e, 1]
    return worst


@njit(cache=True, nogil=True)
def batch_min(Q, chain, pieces, vertices, adjacency, pairs, elements, last, limit, cutoff,
              tol, result):  # pragma: no cover - compiled
    """The smallest margin (N,) of configurations Q (N, nv): the compiled forward
    kinematics (:func:`.kernels.forward`), then :func:`pair_distances`."""
    H = np.zeros((chain.shape[0], 12))
    ne = elements.shape[0]
    out = np.empty((ne, 8))
    refined = np.empty(ne, dtype=np.int64)
    warm = np.zeros((max(1, pairs.shape[0]), 3))
    scratch = np.zeros((SCRATCH, 4))
    for n in range(Q.shape[0]):
        forward(Q[n], chain, H)
        k = pair_distances(H, pieces, vertices, adjacency, pairs, elements, warm, last, limit,
                           cutoff, tol, scratch, out, refined)
        result[n] = out[k, 1] if k >= 0 else math.inf


def pack(pieces: list, pair_pieces: list[tuple[int, int]],
         element_rows: list[tuple[int, np.ndarray, float, int, np.ndarray, float, int, int]]
         ) -> dict[str, np.ndarray]:
    """The tables of the module docstring from :class:`~.convex.Piece` objects, the piece
    pairs (indices into ``pieces``) and per element pair (joint, centre, radius of a, the
    same of b, first and end piece pair)."""
    from scipy.spatial import ConvexHull, QhullError

    table = np.zeros((len(pieces), PIECE_COLUMNS))
    vertices, neighbours = [], []
    total = 0
    for i, p in enumerate(pieces):
        v = np.asarray(p.vertices, dtype=float).reshape(-1, 3)
        table[i, 0:5] = (p.joint, p.kind, total, v.shape[0], p.radius)
        table[i, 5:8] = p.centre
        table[i, 8] = p.reach
        table[i, 9:17] = p.cylinder
        nbrs: list[set[int]] = [set() for _ in range(v.shape[0])]
        if v.shape[0] > SCAN:
            try:
                for s in ConvexHull(v).simplices:
                    for x in s:
                        nbrs[x].update(int(y) for y in s if y != x)
            except QhullError:
                nbrs = [set(range(v.shape[0])) - {x} for x in range(v.shape[0])]
            # every vertex must be reachable: a vertex qhull left out gets every other one
            for x in range(v.shape[0]):
                if not nbrs[x]:
                    nbrs[x] = set(range(v.shape[0])) - {x}
                    for y in nbrs[x]:
                        nbrs[y].add(x)
        vertices.append(v)
        neighbours.extend([sorted(total + y for y in n) for n in nbrs])
        total += v.shape[0]
    offsets = np.zeros(total + 1, dtype=np.int64)
    flat: list[int] = []
    for x, n in enumerate(neighbours):
        flat.extend(n)
        offsets[x + 1] = len(flat)
    adjacency = np.concatenate([offsets + total + 1, np.array(flat, dtype=np.int64)])
    elements = np.zeros((len(element_rows), 12))
    for e, (ja, ca, ra, jb, cb, rb, start, end) in enumerate(element_rows):
        elements[e] = (ja, *ca, ra, jb, *cb, rb, start, end)
    return {"pieces": table,
            "vertices": np.ascontiguousarray(np.vstack(vertices)) if total
            else np.zeros((1, 3)),
            "adjacency": adjacency.astype(np.int64),
            "pairs": np.array(pair_pieces, dtype=np.int64).reshape(-1, 2),
            "elements": elements}
