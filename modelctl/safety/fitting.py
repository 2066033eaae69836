"""Fit a sphere model to any URDF's collision geometry (the automatic form of thesis §8.2).

Each collision element (a mesh, box or cylinder as triangles, :mod:`.surfaces`) is covered
by k spheres along its principal axis, the way eq. 8.1 covers a cylinder along its axis:

1. its surface is refined until no triangle edge exceeds ``spacing``, and the vertices
   are kept;
2. the points are cut along the principal axis (largest variance) into k slabs of equal
   length, and each slab gets a small enclosing ball of its points (Badoiu-Clarkson
   iterations, then the radius that reaches the farthest point) grown by ``clearance``;
   a few rounds of nearest-centre clustering (each point to its nearest centre, each
   sphere the enclosing ball of its points) may shrink that cover (bent links, housings
   that stick out sideways); for a box or cylinder, k equal spheres on its axis (eq. 8.1
   with the count set) are a third candidate; the one with least union volume is kept;
3. the excess of a cover is the volume of the union of its spheres (estimated on a fixed
   quasi-random sample of the cover's bounding box; the element's own volume is the same
   for every k, so less union volume is less excess volume);
4. the budget of ``max_spheres`` is shared greedily: every element starts with one sphere,
   and the next sphere goes to the element whose union volume drops most by it, while the
   drop exceeds ``min_gain`` of that volume (a sphere that saves little costs checks:
   pairs grow with the square of the sphere count);
5. the faces between the points: the enclosure certificate of the triangles
   (:func:`modelctl.safety.enclosure.certify_triangles`, a branch and bound) gives the
   largest depth by which any surface point misses ``clearance``; every sphere of the
   element grows by SLACK (0.1 mm, so that the certificate settles) and by that bound
   (a fraction of a millimetre at the default spacing), and
   the certificate is run again.

A sphere element is covered by itself grown by the clearance.
"""

from __future__ import annotations

import functools
import math
from collections.abc import Mapping
from dataclasses import dataclass

import numpy as np
from numba import njit

from modelctl.errors import ConfigError
from modelctl.model import RobotModel
from modelctl.safety.enclosure import certify_triangles
from modelctl.safety.geometry import Primitive, primitives
from modelctl.safety.surfaces import Surface, subdivide, surfaces

#: refine surfaces until triangle edges are at most this long (m)
SPACING = 0.01
#: the most spheres one element may get
MAX_PER_ELEMENT = 12
#: add a sphere to an element only if it cuts the element's union volume by this fraction
MIN_GAIN = 0.02
#: extra radius (m) so that the certificate of step 5 settles quickly (points exactly on a
#: sphere cannot be proven inside it)
SLACK = 1e-4
#: rounds of nearest-centre refinement of a cover
CLUSTER_ROUNDS = 4
#: Badoiu-Clarkson iterations for one enclosing ball
BALL_ITERATIONS = 50
#: points of the union-volume estimate
VOLUME_SAMPLES = 6000


@dataclass(frozen=True)
class FittedElement:
    """The spheres of one collision element, centres in the frame of its parent joint."""

    name: str
    link: str
    joint: int
    kind: str
    centres: np.ndarray            # (k, 3)
    radii: np.ndarray              # (k,)

    @property
    def volume(self) -> float:
        """Volume of the union of the spheres (m^3, estimated)."""
        return union_volume(self.centres, self.radii)


def union_volume(centres: np.ndarray, radii: np.ndarray, samples: int = VOLUME_SAMPLES) -> float:
    """Volume of a union of spheres: the fraction of a fixed Halton sample of the bounding
    box that lies inside (deterministic, about 1 % error at the default sample size)."""
    lo = (centres - radii[:, None]).min(axis=0)
    hi = (centres + radii[:, None]).max(axis=0)
    u = _halton(samples)
    inside = _inside_fraction(u, lo, hi - lo, np.ascontiguousarray(centres, dtype=float),
                              np.ascontiguousarray(radii, dtype=float))
    return float(inside * np.prod(hi - lo))


@njit(cache=True, nogil=True)
def _inside_fraction(u, lo, size, centres, radii):  # pragma: no cover - compiled
    """The fraction of the points lo + u * size inside some sphere."""
    inside = 0
    for i in range(u.shape[0]):
        x0 = lo[0] + u[i, 0] * size[0]
        x1 = lo[1] + u[i, 1] * size[1]
        x2 = lo[2] + u[i, 2] * size[2]
        for k in range(centres.shape[0]):
            d0, d1, d2 = x0 - centres[k, 0], x1 - centres[k, 1], x2 - centres[k, 2]
            if d0 * d0 + d1 * d1 + d2 * d2 <= radii[k] * radii[k]:
                inside += 1
                break
    return inside / u.shape[0]


@njit(cache=True, nogil=True)
def _nearest(points, centres, owner):  # pragma: no cover - compiled
    """Each point's nearest centre."""
    for i in range(points.shape[0]):
        best, k_best = math.inf, 0
        for k in range(centres.shape[0]):
            d = ((points[i, 0] - centres[k, 0]) ** 2 + (points[i, 1] - centres[k, 1]) ** 2
                 + (points[i, 2] - centres[k, 2]) ** 2)
            if d < best:
                best, k_best = d, k
        owner[i] = k_best


@functools.lru_cache(maxsize=4)
def _halton(n: int) -> np.ndarray:
    out = np.empty((n, 3))
    for dim, base in enumerate((2, 3, 5)):
        i = np.arange(1, n + 1)
        f, r = np.ones(n), np.zeros(n)
        while i.any():
            f /= base
            r += f * (i % base)
            i //= base
        out[:, dim] = r
    return out


def enclosing_ball(points: np.ndarray) -> tuple[np.ndarray, float]:
    """A small ball enclosing ``points`` (N, 3): Badoiu-Clarkson iterations (each moves
    the centre towards the farthest point), then the exact reach; compiled."""
    pts = np.ascontiguousarray(points, dtype=float).reshape(-1, 3)
    centre = np.zeros(3)
    radius = _enclosing_ball(pts, BALL_ITERATIONS, centre)
    return centre, float(radius)


@njit(cache=True, nogil=True)
def _enclosing_ball(points, iterations, c):  # pragma: no cover - compiled
    n = points.shape[0]
    for k in range(3):
        c[k] = 0.0
        for i in range(n):
            c[k] += points[i, k]
        c[k] /= n
    for it in range(1, iterations + 1):
        far, best = 0, -1.0
        for i in range(n):
            d = ((points[i, 0] - c[0]) ** 2 + (points[i, 1] - c[1]) ** 2
                 + (points[i, 2] - c[2]) ** 2)
            if d > best:
                best, far = d, i
        for k in range(3):
            c[k] += (points[far, k] - c[k]) / (it + 1)
    best = 0.0
    for i in range(n):
        d = (points[i, 0] - c[0]) ** 2 + (points[i, 1] - c[1]) ** 2 + (points[i, 2] - c[2]) ** 2
        if d > best:
            best = d
    return math.sqrt(best)


def _slabs(points: np.ndarray, k: int, grow: float) -> tuple[np.ndarray, np.ndarray]:
    """k balls, one per slab of equal length along the principal axis, grown by ``grow``."""
    mean = points.mean(axis=0)
    _, _, vt = np.linalg.svd(points - mean, full_matrices=False)
    t = (points - mean) @ vt[0]
    edges = np.linspace(t.min(), t.max(), k + 1)
    centres, radii = [], []
    for i in range(k):
        last = i == k - 1
        mask = (t >= edges[i]) & ((t <= edges[i + 1]) if last else (t < edges[i + 1]))
        if not mask.any():
            continue
        c, r = enclosing_ball(points[mask])
        centres.append(c)
        radii.append(r + grow)
    return np.array(centres), np.array(radii)


def _clusters(points: np.ndarray, centres: np.ndarray, grow: float,
              rounds: int = CLUSTER_ROUNDS) -> tuple[np.ndarray, np.ndarray]:
    """Refine a cover: each point goes to the sphere it needs least radius from (nearest
    centre), each sphere becomes the enclosing ball of its points; keeps the best round."""
    best_c, best_r, best_v = centres, None, math.inf
    c = centres
    pts = np.ascontiguousarray(points, dtype=float)
    owner = np.zeros(pts.shape[0], dtype=np.int64)
    for _ in range(rounds):
        _nearest(pts, np.ascontiguousarray(c, dtype=float), owner)
        cs, rs = [], []
        for k in range(c.shape[0]):
            mine = points[owner == k]
            if mine.shape[0]:
                ck, rk = enclosing_ball(mine)
                cs.append(ck)
                rs.append(rk + grow)
        c, r = np.array(cs), np.array(rs)
        v = union_volume(c, r)
        if v < best_v:
            best_c, best_r, best_v = c, r, v
    assert best_r is not None
    return best_c, best_r


def candidates(surface: Surface, clearance: float, spacing: float = SPACING,
               max_k: int = MAX_PER_ELEMENT, primitive: Primitive | None = None
               ) -> list[tuple[np.ndarray, np.ndarray]]:
    """The covers of one element with 1, 2, ... max_k spheres (centres, radii): slabs
    along the principal axis, refined by nearest-centre clustering, the smaller union."""
    if surface.ball is not None:
        c, r = surface.ball
        return [(c[None, :].copy(), np.array([r + clearance]))]
    points = subdivide(surface.triangles, spacing)
    out = []
    for k in range(1, max_k + 1):
        options = [_slabs(points, k, clearance)]
        if k > 1:
            options.append(_clusters(points, options[0][0], clearance))
        if primitive is not None:
            options.append(axis_cover(primitive, k, clearance))
        out.append(min(options, key=lambda cr: union_volume(*cr)))
    return out


def axis_cover(prim: Primitive, k: int, clearance: float) -> tuple[np.ndarray, np.ndarray]:
    """k equal spheres on the axis of a box or cylinder (eq. 8.1 with k set, radius free):
    each covers a slice of length L/k, so r = sqrt(rho^2 + (L/2k)^2) + clearance."""
    axis, half_length, rho = prim.axis()
    h = half_length / k
    t = -half_length + h * (2 * np.arange(k) + 1)
    centres = prim.to_joint(t[:, None] * axis[None, :])
    return centres, np.full(k, math.hypot(rho, h) + clearance)


class Fitter:
    """The candidate covers of every element of a model, computed once; :meth:`choose`
    picks one per element within a budget (see the module docstring)."""

    def __init__(self, model: RobotModel, clearance: float, spacing: float = SPACING) -> None:
        self.model, self.clearance = model, clearance
        self.elements = surfaces(model)
        if not self.elements:
            raise ConfigError(f"{model.urdf.path}: has no <collision> elements; a sphere "
                              "model covers collision geometry, add some to the URDF")
        prims = {p.index: p for p in primitives(model)}
        self.options = [candidates(e, clearance, spacing, primitive=prims.get(e.index))
                        for e in self.elements]
        self.volume = [[union_volume(c, r) for c, r in opts] for opts in self.options]
        self._final: dict[tuple[int, int], np.ndarray] = {}

    def choose(self, max_spheres: int, min_gain: float = MIN_GAIN,
               minimum: Mapping[str, int] | None = None) -> tuple[FittedElement, ...]:
        """One cover per element: at least ``minimum[name]`` spheres where given, then the
        greedy share of the rest of the budget."""
        if max_spheres < len(self.elements):
            raise ConfigError(f"--max-spheres {max_spheres} is below the number of collision "
                              f"elements ({len(self.elements)}); allow at least one sphere each")
        minimum = minimum or {}
        chosen = [min(len(self.options[e]), max(1, minimum.get(el.name, 1))) - 1
                  for e, el in enumerate(self.elements)]
        size = [[r.size for _, r in opts] for opts in self.options]
        total = sum(size[e][k] for e, k in enumerate(chosen))
        while True:
            best, gain = -1, 0.0
            for e, k in enumerate(chosen):
                if k + 1 >= len(self.options[e]):
                    continue
                extra = size[e][k + 1] - size[e][k]
                drop = self.volume[e][k] - self.volume[e][k + 1]
                if total + extra > max_spheres or drop < min_gain * self.volume[e][k]:
                    continue
                if drop / max(extra, 1) > gain:
                    best, gain = e, drop / max(extra, 1)
            if best < 0:
                break
            total += size[best][chosen[best] + 1] - size[best][chosen[best]]
            chosen[best] += 1
        return tuple(self._element(e, k) for e, k in enumerate(chosen))

    def count(self, name: str, fitted: tuple[FittedElement, ...]) -> int:
        return next(len(f.radii) for f in fitted if f.name == name)

    def _element(self, e: int, k: int) -> FittedElement:
        el = self.elements[e]
        centres, radii = self.options[e][k]
        if (e, k) not in self._final:
            if el.ball is None:
                radii = radii + SLACK
                for _ in range(3):      # grow by the certified shortfall (faces between points)
                    cert = certify_triangles(el.name, el.link, el.kind, el.triangles, centres,
                                             radii - self.clearance)
                    if cert.ok:
                        break
                    radii = radii + max(cert.bound, 0.0) + 1e-6
            self._final[(e, k)] = radii
        return FittedElement(el.name, el.link, el.joint, el.kind, centres, self._final[(e, k)])


def fit(model: RobotModel, clearance: float, max_spheres: int, spacing: float = SPACING,
        min_gain: float = MIN_GAIN) -> tuple[FittedElement, ...]:
    """Spheres for every collision element of ``model`` (see the module docstring)."""
    return Fitter(model, clearance, spacing).choose(max_spheres, min_gain)


def link_centres(model: RobotModel, element: FittedElement) -> np.ndarray:
    """The centres of ``element`` in the frame of its link (as the .toml gives them)."""
    M = model.pin.frames[model.pin.getFrameId(element.link)].placement
    return (element.centres - np.array(M.translation)) @ np.array(M.rotation)
