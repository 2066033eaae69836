"""Convex pieces of the collision geometry, for the exact pairs (issue 21).

A non-convex mesh (the UR5's links) is split into pieces, each the convex hull of a group
of the mesh's own triangles, so the pieces together contain every triangle: the distance
between two sets of pieces is never more than the distance between the two surfaces, by
construction, whatever the grouping. The grouping only decides how tight the pieces are.
Distances between convex pieces are cheap and compiled (:mod:`.gjk`); coal's distance
between two non-convex meshes cost 100-500 µs per pair (docs/performance.md).

The split ("greedy plane cuts of the surface"): the triangles are first refined until no
edge exceeds ``max_edge`` (the pieces follow the surface more closely; refined triangles
lie on the original ones), then, starting from one group, the group whose best cut lowers
the sum of the hull volumes most is cut in two, while that sum exceeds ``target`` times the
mesh's volume and fewer than ``max_pieces`` pieces exist. A cut is a plane across one of
the group's three principal axes at one of a few quantiles of its triangle centroids; each
triangle goes to the side of its centroid. Convex meshes (hull volume within 0.1 % of the
mesh's, as the Panda's) are one piece: their hull.

Primitives are their own pieces: a box is a polytope of its 8 corners, a sphere one point
swept by its radius, a cylinder the exact cylinder (:data:`.gjk.CYLINDER`).

``modelctl spheres fit`` computes the grouping once and stores it beside the URDF
(:mod:`.piece_file`); the hulls are rebuilt from the mesh at load, so a stale or edited
file can make pieces looser, never unsound.
"""

from __future__ import annotations

import math
from collections.abc import Mapping, Sequence
from dataclasses import dataclass

import numpy as np
from scipy.spatial import ConvexHull, QhullError

from modelctl.model import RobotModel
from modelctl.safety.geometry import primitives
from modelctl.safety.gjk import CYLINDER, POLYTOPE
from modelctl.safety.surfaces import Surface, surfaces

#: refine triangles to at most this fraction of the element's largest extent
EDGE_FRACTION = 1.0 / 12.0
#: at most this many pieces per mesh
MAX_PIECES = 10
#: stop splitting once the hulls' volumes add up to at most this times the mesh's volume
TARGET = 1.08
#: a mesh is convex when its volume is at least this fraction of its hull's
CONVEX = 1.0 - 1e-3
#: cuts tried across each principal axis (quantiles of the triangle centroids)
QUANTILES = (0.2, 0.35, 0.5, 0.65, 0.8)


@dataclass(frozen=True, eq=False)
class Piece:
    """One convex piece, in the frame of its parent joint (m)."""

    joint: int
    kind: int                       # gjk.POLYTOPE or gjk.CYLINDER
    vertices: np.ndarray            # (k, 3) polytope vertices (empty for a cylinder)
    #: cylinder: centre (3), unit axis (3), half length, radius; zeros for a polytope
    cylinder: np.ndarray
    #: the polytope is swept by a sphere of this radius (a sphere element: one vertex)
    radius: float
    centre: np.ndarray              # (3,) centre of a sphere enclosing the piece
    reach: float                    # its radius (sweep included)


@dataclass(frozen=True, eq=False)
class ElementPieces:
    """The convex pieces of one collision element."""

    name: str
    index: int                      # in model.geometry
    joint: int
    pieces: tuple[Piece, ...]
    #: for a split mesh: the cuts (:func:`split`, joint frame) and the refinement (m)
    cuts: tuple[tuple[float, ...], ...] = ()
    edge: float = 0.0

    @property
    def centre(self) -> np.ndarray:
        return _enclosing(np.vstack([p.centre for p in self.pieces]),
                          np.array([p.reach for p in self.pieces]))[0]

    @property
    def reach(self) -> float:
        return _enclosing(np.vstack([p.centre for p in self.pieces]),
                          np.array([p.reach for p in self.pieces]))[1]


# -- geometry helpers ------------------------------------------------------------------------
def mesh_volume(triangles: np.ndarray) -> float:
    """|volume| enclosed by a closed triangle surface (divergence theorem)."""
    a, b, c = triangles[:, 0], triangles[:, 1], triangles[:, 2]
    return abs(float(np.einsum("ij,ij->i", a, np.cross(b, c)).sum()) / 6.0)


def refine_triangles(triangles: np.ndarray, max_edge: float) -> np.ndarray:
    """Triangles (T, 3, 3) split into four at their edge midpoints until no edge exceeds
    ``max_edge``; every refined triangle lies on an original one."""
    done = []
    tris = triangles
    while tris.shape[0]:
        edges = np.linalg.norm(tris - np.roll(tris, 1, axis=1), axis=2).max(axis=1)
        long = edges > max_edge
        done.append(tris[~long])
        tris = tris[long]
        if not tris.shape[0]:
            break
        a, b, c = tris[:, 0], tris[:, 1], tris[:, 2]
        ab, bc, ca = (a + b) / 2, (b + c) / 2, (c + a) / 2
        tris = np.concatenate([np.stack(x, axis=1) for x in
                               ((a, ab, ca), (ab, b, bc), (ca, bc, c), (ab, bc, ca))])
    return np.concatenate(done) if done else triangles[:0]


def hull_vertices(points: np.ndarray) -> np.ndarray:
    """The vertices of the convex hull of ``points`` (all distinct points when the hull is
    flat or degenerate: their hull is then still theirs)."""
    pts = np.unique(points, axis=0)
    if pts.shape[0] > 4:
        try:
            return pts[ConvexHull(pts).vertices]
        except QhullError:
            pass
    return pts


def _hull_volume(points: np.ndarray) -> float:
    try:
        return float(ConvexHull(points).volume)
    except (QhullError, ValueError):
        return 0.0


def _enclosing(centres: np.ndarray, radii: np.ndarray) -> tuple[np.ndarray, float]:
    """A sphere enclosing spheres (centres, radii): about their bounding box's centre."""
    lo = (centres - radii[:, None]).min(axis=0)
    hi = (centres + radii[:, None]).max(axis=0)
    c = 0.5 * (lo + hi)
    return c, float((np.linalg.norm(centres - c, axis=1) + radii).max())


def _bounding(vertices: np.ndarray) -> tuple[np.ndarray, float]:
    """A small sphere enclosing ``vertices``: the better of the bounding box's centre and
    a few Badoiu-Clarkson steps, with its exact reach."""
    c = 0.5 * (vertices.min(axis=0) + vertices.max(axis=0))
    r = float(np.linalg.norm(vertices - c, axis=1).max())
    x = c.copy()
    for i in range(1, 33):
        far = vertices[int(np.argmax(np.linalg.norm(vertices - x, axis=1)))]
        x = x + (far - x) / (i + 1)
    rx = float(np.linalg.norm(vertices - x, axis=1).max())
    return (x, rx) if rx < r else (c, r)


def polytope(joint: int, vertices: np.ndarray, radius: float = 0.0) -> Piece:
    """A polytope piece (the convex hull of ``vertices``, swept by ``radius``)."""
    v = np.ascontiguousarray(vertices, dtype=float).reshape(-1, 3)
    c, r = _bounding(v)
    return Piece(joint, POLYTOPE, v, np.zeros(8), float(radius), c,
                 r + float(radius))


def cylinder(joint: int, centre: np.ndarray, axis: np.ndarray, half_length: float,
             radius: float) -> Piece:
    row = np.concatenate([centre, axis, [half_length, radius]])
    return Piece(joint, CYLINDER, np.zeros((0, 3)), row, 0.0, np.array(centre, float),
                 math.hypot(half_length, radius))


# -- the split ------------------------------------------------------------------------------
def clip(triangles: np.ndarray, normal: np.ndarray, offset: float
         ) -> tuple[np.ndarray, np.ndarray]:
    """The triangles cut by the plane n . x = offset: (the parts with n . x <= offset, the
    parts with n . x >= offset); every part lies on its original triangle."""
    d = triangles @ normal - offset                               # (T, 3)
    low, high = (d < 0.0).all(axis=1), (d >= 0.0).all(axis=1)
    cross = ~(low | high)
    parts_low, parts_high = [triangles[low]], [triangles[high]]
    if cross.any():
        t, dd = triangles[cross], d[cross]
        neg = dd < 0.0
        lone_neg = neg.sum(axis=1) == 1            # one vertex below, two above
        # the vertex alone on its side first, order (cyclic) kept
        lone = np.where(lone_neg, np.argmax(neg, axis=1), np.argmax(~neg, axis=1))
        idx = (lone[:, None] + np.arange(3)[None, :]) % 3
        t = np.take_along_axis(t, idx[:, :, None], axis=1)
        dd = np.take_along_axis(dd, idx, axis=1)
        a, b, c = t[:, 0], t[:, 1], t[:, 2]
        pab = a + (b - a) * (dd[:, 0] / (dd[:, 0] - dd[:, 1]))[:, None]
        pac = a + (c - a) * (dd[:, 0] / (dd[:, 0] - dd[:, 2]))[:, None]
        tip = np.stack([a, pab, pac], axis=1)
        rest = np.concatenate([np.stack([pab, b, c], axis=1), np.stack([pab, c, pac], axis=1)])
        rest_low = np.concatenate([~lone_neg, ~lone_neg])
        parts_low += [tip[lone_neg], rest[rest_low]]
        parts_high += [tip[~lone_neg], rest[~rest_low]]
    return np.concatenate(parts_low), np.concatenate(parts_high)


def _best_cut(tris: np.ndarray) -> tuple[float, np.ndarray | None, float]:
    """(sum of the two hull volumes, plane normal, offset) of the best cut of a group."""
    if tris.shape[0] < 4:
        return math.inf, None, 0.0
    centroids = tris.mean(axis=1)
    mean = centroids.mean(axis=0)
    try:
        _, _, vt = np.linalg.svd(centroids - mean, full_matrices=False)
    except np.linalg.LinAlgError:
        return math.inf, None, 0.0
    best, best_n, best_o = math.inf, None, 0.0
    for axis in vt:
        t = centroids @ axis
        for q in np.quantile(t, QUANTILES):
            low, high = clip(tris, axis, float(q))
            if not low.shape[0] or not high.shape[0]:
                continue
            v = _hull_volume(low.reshape(-1, 3)) + _hull_volume(high.reshape(-1, 3))
            if v < best:
                best, best_n, best_o = v, axis.copy(), float(q)
    return best, best_n, best_o


def apply_cuts(triangles: np.ndarray, cuts: Sequence[Sequence[float]]) -> list[np.ndarray]:
    """The groups of triangles after the cuts [group, nx, ny, nz, offset], in order: each
    moves the part of its group at n . x >= offset into a new group."""
    groups = [triangles]
    for g, nx, ny, nz, o in cuts:
        g = int(g)
        if not 0 <= g < len(groups):
            raise ValueError(f"cut of piece {g}, but only {len(groups)} pieces exist")
        n = np.array([nx, ny, nz], dtype=float)
        low, high = clip(groups[g], n / np.linalg.norm(n), float(o))
        groups[g] = low
        groups.append(high)
    return [g for g in groups if g.shape[0]]


def split(triangles: np.ndarray, max_pieces: int = MAX_PIECES, target: float = TARGET
          ) -> list[tuple[int, float, float, float, float]]:
    """The cuts of a surface into convex pieces (see the module docstring)."""
    volume = mesh_volume(triangles)
    groups = [triangles]
    hulls = [_hull_volume(triangles.reshape(-1, 3))]
    cuts: list[tuple[int, float, float, float, float]] = []
    best: dict[int, tuple[float, np.ndarray | None, float]] = {}
    while len(groups) < max_pieces and sum(hulls) > target * volume:
        for g in range(len(groups)):
            if g not in best:
                best[g] = _best_cut(groups[g])
        gains = [hulls[g] - best[g][0] for g in range(len(groups))]
        g = int(np.argmax(gains))
        _, n, o = best[g]
        if n is None or gains[g] <= 1e-3 * volume:
            break
        low, high = clip(groups[g], n, o)
        groups[g] = low
        groups.append(high)
        hulls[g] = _hull_volume(low.reshape(-1, 3))
        hulls.append(_hull_volume(high.reshape(-1, 3)))
        cuts.append((g, float(n[0]), float(n[1]), float(n[2]), o))
        del best[g]
    return cuts


def _edge(triangles: np.ndarray) -> float:
    pts = triangles.reshape(-1, 3)
    return float((pts.max(axis=0) - pts.min(axis=0)).max()) * EDGE_FRACTION


def is_convex(triangles: np.ndarray) -> bool:
    """Whether a closed mesh is its own hull (volume within 0.1 %)."""
    return mesh_volume(triangles) >= CONVEX * _hull_volume(triangles.reshape(-1, 3))


def mesh_pieces(surface: Surface, cuts: Sequence[Sequence[float]] | None = None,
                edge: float | None = None) -> ElementPieces:
    """The pieces of a mesh element (triangles in its joint frame): ``cuts`` (as
    :func:`split` gives them, in the joint frame) of the triangles refined to ``edge``;
    without cuts one hull."""
    tris = surface.triangles
    if not cuts:
        return ElementPieces(surface.name, surface.index, surface.joint,
                             (polytope(surface.joint, hull_vertices(tris.reshape(-1, 3))),))
    refined = refine_triangles(tris, edge if edge else _edge(tris))
    groups = apply_cuts(refined, cuts)
    return ElementPieces(surface.name, surface.index, surface.joint,
                         tuple(polytope(surface.joint, hull_vertices(g.reshape(-1, 3)))
                               for g in groups),
                         tuple(tuple(float(v) for v in c) for c in cuts),
                         edge if edge else _edge(tris))


def fit_pieces(surface: Surface, max_pieces: int = MAX_PIECES, target: float = TARGET
               ) -> ElementPieces:
    """The pieces of a mesh element, split here (convex meshes: one hull)."""
    if is_convex(surface.triangles) or max_pieces <= 1:
        return mesh_pieces(surface)
    edge = _edge(surface.triangles)
    cuts = split(refine_triangles(surface.triangles, edge), max_pieces, target)
    return mesh_pieces(surface, cuts, edge)


def element_pieces(model: RobotModel, indices: set[int] | None = None,
                   cuts: Mapping[str, tuple[Sequence[Sequence[float]], float]] | None = None,
                   split_others: bool = True) -> dict[int, ElementPieces]:
    """The pieces of the model's collision elements (those of ``indices``, else all):
    meshes cut by ``cuts[name]`` = (cuts, edge) in the joint frame; the other meshes split
    here (:func:`fit_pieces`), or with ``split_others=False`` one hull each."""
    prims = {p.index: p for p in primitives(model)}
    out: dict[int, ElementPieces] = {}
    cuts = cuts or {}
    for s in surfaces(model):
        if indices is not None and s.index not in indices:
            continue
        p = prims.get(s.index)
        if s.kind == "mesh":
            if s.name in cuts:
                c, edge = cuts[s.name]
                out[s.index] = mesh_pieces(s, c, edge)
            else:
                out[s.index] = fit_pieces(s) if split_others else mesh_pieces(s)
        elif s.kind == "sphere":
            assert s.ball is not None
            c, r = s.ball
            out[s.index] = ElementPieces(s.name, s.index, s.joint,
                                         (polytope(s.joint, c[None, :], r),))
        elif s.kind == "cylinder" and p is not None:
            axis, half, radius = p.axis()
            centre = p.translation
            out[s.index] = ElementPieces(s.name, s.index, s.joint,
                                         (cylinder(s.joint, centre, p.rotation @ axis,
                                                   half, radius),))
        else:                                   # a box: its corners
            out[s.index] = ElementPieces(s.name, s.index, s.joint,
                                         (polytope(s.joint,
                                                   np.unique(s.triangles.reshape(-1, 3),
                                                             axis=0)),))
    return out
