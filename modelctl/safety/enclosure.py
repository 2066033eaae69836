"""A rigorous certificate that the sphere model encloses the collision geometry (thesis §8.2).

The sphere model is only as safe as its covering: if every point of a link's collision
primitives lies inside the union of that link's spheres, two links whose spheres are apart
cannot touch, so the sphere check misses no collision *by construction*. Sampling
configurations cannot show that (thin slivers are easily missed); this module proves it.

For the spheres (c_k, r_k) of one body, f(x) = min_k (|x - c_k| - r_k) is negative inside
the union and 1-Lipschitz, so on a cube of side s centred at x, f <= f(x) + s*sqrt(3)/2.
A branch and bound over cubes in the primitive's frame maximises f over the solid:

- start from a grid of cubes over the primitive's bounding box, keeping only cubes that
  intersect the solid (exact cube/box, cube/cylinder and cube/sphere tests);
- each cube gives an upper bound f(x) + s*sqrt(3)/2 on f over it, and a lower bound
  f(x') at x', the point of the solid closest to its centre (x' = x for inside centres);
- a cube is settled when its upper bound cannot raise the best lower bound by more than
  ``tolerance`` and either is <= 0 (the cube is certified inside the union) or a
  counter-example is already known; the others are split into 8 children, down to
  ``min_size``.

Result per primitive: ``slack`` = the largest f found at a point of the solid (how deep
the shallowest point lies: -0.002 means 2 mm inside a sphere), ``bound`` = a proven upper
bound on f over the whole solid (``bound <= 0`` is the certificate), the number of cubes
evaluated, and, when ``slack > 0``, that point as a counter-example (a point of the
solid more than 1 nm outside every sphere). Points are in the frame of the primitive's parent joint,
i.e. the frame of the link the primitive belongs to. Meshes are certified on their surface
(every vertex and every point of every face inside the union) by
:func:`certify_triangles`.
"""

from __future__ import annotations

import contextlib
import dataclasses
import math
from dataclasses import dataclass

import numpy as np
from numba import njit

from modelctl.model import RobotModel
from modelctl.safety.geometry import Primitive, primitives
from modelctl.safety.proof_cache import ProofCache, digest, source_digest
from modelctl.safety.spheres import SphereModel
from modelctl.safety.surfaces import surfaces

#: settle a cube when it cannot raise the worst slack by more than this (m)
TOLERANCE = 2e-5
#: smallest cube side (m); cubes still open at this size leave the result uncertain
MIN_SIZE = 5e-6
#: stop refining (uncertain) if more cubes than this are open at one level
MAX_OPEN = 2_000_000
#: a point counts as outside the spheres only if f exceeds this (m): rounding, not geometry
OUTSIDE = 1e-9

_HALF_DIAGONAL = math.sqrt(3.0) / 2.0
_CHILDREN = np.array([[i, j, k] for i in (-1, 1) for j in (-1, 1) for k in (-1, 1)], float)


@dataclass(frozen=True)
class Enclosure:
    """The enclosure certificate of one collision geometry (see the module docstring)."""

    name: str                        # "link/name"
    link: str
    kind: str                        # "cylinder", "box", "sphere" or "mesh"
    #: "enclosed", "not enclosed", "uncertain", "no spheres" or "not certifiable"
    status: str
    spheres: int                     # spheres on the same body
    slack: float                     # max f found on the solid (m); nan if not computed
    bound: float                     # proven upper bound on f over the solid (m)
    cubes: int
    #: a point of the solid outside every sphere (link frame, m), if one was found
    counterexample: tuple[float, float, float] | None = None

    @property
    def ok(self) -> bool:
        return self.status == "enclosed"

    def as_dict(self) -> dict[str, object]:
        def num(v: float) -> float | None:
            return float(v) if math.isfinite(v) else None

        return {"name": self.name, "link": self.link, "kind": self.kind,
                "status": self.status, "ok": self.ok, "spheres": self.spheres,
                "slack_m": num(self.slack), "bound_m": num(self.bound), "cubes": self.cubes,
                "counterexample_m": (list(self.counterexample)
                                     if self.counterexample is not None else None)}


# -- geometry of the solid, in the primitive's own frame ------------------------------------
def closest_point(prim: Primitive, points: np.ndarray) -> np.ndarray:
    """The point of the solid closest to each of ``points`` (N, 3), primitive frame."""
    if prim.kind == "box":
        h = np.array(prim.size)
        return np.clip(points, -h, h)
    out = np.array(points, dtype=float)
    if prim.kind == "cylinder":
        r, hl = prim.size
        rho = np.hypot(out[:, 0], out[:, 1])
        scale = np.minimum(1.0, r / np.maximum(rho, 1e-300))
        out[:, :2] *= scale[:, None]
        out[:, 2] = np.clip(out[:, 2], -hl, hl)
        return out
    r = prim.size[0]
    norm = np.linalg.norm(out, axis=1)
    return out * np.minimum(1.0, r / np.maximum(norm, 1e-300))[:, None]


def _cubes_meet_solid(prim: Primitive, centres: np.ndarray, half: float) -> np.ndarray:
    """Mask of axis-aligned cubes (centre, half side) that intersect the solid (exact)."""
    gap = np.maximum(np.abs(centres) - half, 0.0)    # nearest point of the cube to the origin
    if prim.kind == "box":
        return np.all(gap <= np.array(prim.size), axis=1)
    if prim.kind == "cylinder":
        r, hl = prim.size
        return (gap[:, 2] <= hl) & (np.hypot(gap[:, 0], gap[:, 1]) <= r)
    return np.linalg.norm(gap, axis=1) <= prim.size[0]


def depth_function(points: np.ndarray, centres: np.ndarray, radii: np.ndarray) -> np.ndarray:
    """f(x) = min_k (|x - c_k| - r_k) for points (N, 3): < 0 inside the union of spheres."""
    out = np.full(points.shape[0], np.inf)
    for c, r in zip(centres, radii, strict=True):
        d = points - c
        np.minimum(out, np.sqrt(np.einsum("ij,ij->i", d, d)) - r, out=out)
    return out


# -- the branch and bound ------------------------------------------------------------------
def certify(prim: Primitive, centres: np.ndarray, radii: np.ndarray,
            tolerance: float = TOLERANCE, min_size: float = MIN_SIZE) -> Enclosure:
    """Certify that ``prim`` lies inside the spheres (centres in its joint frame, radii)."""
    centres = np.asarray(centres, dtype=float).reshape(-1, 3)
    radii = np.asarray(radii, dtype=float)
    if centres.shape[0] == 0:
        origin = tuple(float(v) for v in prim.translation)
        return Enclosure(prim.name, prim.link, prim.kind, "no spheres", 0, math.inf,
                         math.inf, 0, origin)   # type: ignore[arg-type]
    local = (centres - prim.translation) @ prim.rotation      # into the primitive frame
    h = prim.half_extents()
    side = 2.0 * float(np.min(h))
    counts = np.maximum(1, np.ceil(2.0 * h / side - 1e-9)).astype(int)
    axes = [(np.arange(n) + 0.5) * side - n * side / 2.0 for n in counts]
    cubes = np.stack(np.meshgrid(*axes, indexing="ij"), axis=-1).reshape(-1, 3)
    cubes = cubes[_cubes_meet_solid(prim, cubes, side / 2.0)]
    best, best_point = -math.inf, np.zeros(3)
    settled_bound = -math.inf          # max upper bound over settled cubes
    evaluated = 0
    open_bound = -math.inf
    while cubes.shape[0]:
        evaluated += cubes.shape[0]
        inner = closest_point(prim, cubes)
        f_inner = depth_function(inner, local, radii)
        k = int(np.argmax(f_inner))
        if f_inner[k] > best:
            best, best_point = float(f_inner[k]), inner[k]
        upper = depth_function(cubes, local, radii) + side * _HALF_DIAGONAL
        settled = (upper <= best + tolerance) & ((upper <= 0.0) | (best > OUTSIDE))
        if settled.any():
            settled_bound = max(settled_bound, float(upper[settled].max()))
        cubes, upper = cubes[~settled], upper[~settled]
        if not cubes.shape[0]:
            break
        if side / 2.0 < min_size or 8 * cubes.shape[0] > MAX_OPEN:
            open_bound = float(upper.max())
            break
        side /= 2.0
        children = (cubes[:, None, :] + _CHILDREN[None, :, :] * (side / 2.0)).reshape(-1, 3)
        cubes = children[_cubes_meet_solid(prim, children, side / 2.0)]
    bound = max(best, settled_bound, open_bound)
    if best > OUTSIDE:
        status = "not enclosed"
        point = prim.to_joint(best_point[None, :])[0]
        example: tuple[float, float, float] | None = (float(point[0]), float(point[1]),
                                                      float(point[2]))
    else:
        status = "enclosed" if bound <= 0.0 else "uncertain"
        example = None
    return Enclosure(prim.name, prim.link, prim.kind, status, int(centres.shape[0]), best,
                     bound, evaluated, example)


def certify_triangles(name: str, link: str, kind: str, triangles: np.ndarray,
                      centres: np.ndarray, radii: np.ndarray, tolerance: float = TOLERANCE,
                      min_size: float = MIN_SIZE) -> Enclosure:
    """Certify that every point of the triangles (T, 3, 3) lies inside the spheres.

    The surface counterpart of :func:`certify` (for meshes: their vertices and the faces
    between them). On a triangle with centroid g and vertices v_i, every point lies within
    rho = max |v_i - g| of g, so f <= f(g) + rho there (f is 1-Lipschitz); a triangle is
    certified when that bound is <= 0, a counter-example is a vertex with f > 0, and the
    others are split into four at their edge midpoints, down to ``min_size``. Compiled
    (:func:`_certify_triangles`), depth first: the proven bound does not depend on the
    order in which triangles are settled.
    """
    centres = np.ascontiguousarray(centres, dtype=float).reshape(-1, 3)
    radii = np.ascontiguousarray(radii, dtype=float)
    if centres.shape[0] == 0:
        return Enclosure(name, link, kind, "no spheres", 0, math.inf, math.inf, 0)
    tris = np.ascontiguousarray(triangles, dtype=float).reshape(-1, 3, 3)
    point = np.zeros(3)
    stats = np.zeros(4)
    _certify_triangles(tris, centres, radii, tolerance, min_size, MAX_OPEN, point, stats)
    best, settled_bound, open_bound, evaluated = stats
    bound = max(best, settled_bound, open_bound)
    if best > OUTSIDE:
        status = "not enclosed"
        example: tuple[float, float, float] | None = (float(point[0]), float(point[1]),
                                                      float(point[2]))
    else:
        status = "enclosed" if bound <= 0.0 else "uncertain"
        example = None
    return Enclosure(name, link, kind, status, int(centres.shape[0]), float(best),
                     float(bound), int(evaluated), example)


@njit(cache=True, nogil=True)
def _depth_at(x0, x1, x2, centres, radii):  # pragma: no cover - compiled
    f = math.inf
    for k in range(centres.shape[0]):
        d0, d1, d2 = x0 - centres[k, 0], x1 - centres[k, 1], x2 - centres[k, 2]
        v = math.sqrt(d0 * d0 + d1 * d1 + d2 * d2) - radii[k]
        if v < f:
            f = v
    return f


@njit(cache=True, nogil=True)
def _certify_triangles(tris, centres, radii, tolerance, min_size, max_open, point, stats
                       ):  # pragma: no cover - compiled
    """The branch and bound of :func:`certify_triangles`: stats = (best f found, max
    upper bound of the settled triangles, of those left open, triangles evaluated);
    ``point`` the point of the best f."""
    best = -math.inf
    for t in range(tris.shape[0]):
        for v in range(3):
            f = _depth_at(tris[t, v, 0], tris[t, v, 1], tris[t, v, 2], centres, radii)
            if f > best:
                best = f
                point[0], point[1], point[2] = tris[t, v, 0], tris[t, v, 1], tris[t, v, 2]
    settled = -math.inf
    open_bound = -math.inf
    evaluated = 0
    capacity = tris.shape[0] + 3 * 80 + 8
    stack = np.empty((capacity, 3, 3))
    stack[:tris.shape[0]] = tris
    top = tris.shape[0]
    while top > 0:
        top -= 1
        a0, a1, a2 = stack[top, 0, 0], stack[top, 0, 1], stack[top, 0, 2]
        b0, b1, b2 = stack[top, 1, 0], stack[top, 1, 1], stack[top, 1, 2]
        c0, c1, c2 = stack[top, 2, 0], stack[top, 2, 1], stack[top, 2, 2]
        evaluated += 1
        g0, g1, g2 = (a0 + b0 + c0) / 3.0, (a1 + b1 + c1) / 3.0, (a2 + b2 + c2) / 3.0
        rho = math.sqrt((a0 - g0) ** 2 + (a1 - g1) ** 2 + (a2 - g2) ** 2)
        rho = max(rho, math.sqrt((b0 - g0) ** 2 + (b1 - g1) ** 2 + (b2 - g2) ** 2))
        rho = max(rho, math.sqrt((c0 - g0) ** 2 + (c1 - g1) ** 2 + (c2 - g2) ** 2))
        f = _depth_at(g0, g1, g2, centres, radii)
        if f > best:
            best = f
            point[0], point[1], point[2] = g0, g1, g2
        upper = f + rho
        if upper <= best + tolerance and (upper <= 0.0 or best > OUTSIDE):
            settled = max(settled, upper)
            continue
        if rho < min_size or evaluated > max_open or top + 4 > capacity:
            open_bound = max(open_bound, upper)
            continue
        ab0, ab1, ab2 = (a0 + b0) / 2, (a1 + b1) / 2, (a2 + b2) / 2
        bc0, bc1, bc2 = (b0 + c0) / 2, (b1 + c1) / 2, (b2 + c2) / 2
        ca0, ca1, ca2 = (c0 + a0) / 2, (c1 + a1) / 2, (c2 + a2) / 2
        for child in range(4):
            s = stack[top]
            if child == 0:
                p0, p1, p2 = (a0, a1, a2), (ab0, ab1, ab2), (ca0, ca1, ca2)
            elif child == 1:
                p0, p1, p2 = (ab0, ab1, ab2), (b0, b1, b2), (bc0, bc1, bc2)
            elif child == 2:
                p0, p1, p2 = (ca0, ca1, ca2), (bc0, bc1, bc2), (c0, c1, c2)
            else:
                p0, p1, p2 = (ab0, ab1, ab2), (bc0, bc1, bc2), (ca0, ca1, ca2)
            for i in range(3):
                s[0, i] = p0[i]
                s[1, i] = p1[i]
                s[2, i] = p2[i]
            top += 1
    stats[0] = best
    stats[1] = settled
    stats[2] = open_bound
    stats[3] = evaluated


def check_enclosure(model: RobotModel, spheres: SphereModel, tolerance: float = TOLERANCE,
                    min_size: float = MIN_SIZE, cache: ProofCache | None = None
                    ) -> tuple[Enclosure, ...]:
    """The certificate of every collision geometry of ``model`` against its body's spheres;
    with a ``cache`` (:mod:`.proof_cache`), each element's certificate is read back when
    its geometry, spheres and tolerances (and this module) are those it was proven for."""
    prims = {p.index: p for p in primitives(model)}
    meshes = {s.index: s for s in surfaces(model) if s.kind == "mesh"}
    source = source_digest(__file__) if cache is not None else ""
    out = []
    for k, obj in enumerate(model.geometry.geometryObjects):
        prim = prims.get(k)
        if prim is None:
            surf = meshes.get(k)
            if surf is None:
                out.append(Enclosure(obj.name, obj.name.split("/", 1)[0], "other",
                                     "not certifiable", 0, math.nan, math.nan, 0))
                continue
            mine = spheres.joints == surf.joint
            args = (surf.name, surf.link, "mesh", surf.triangles, spheres.local[mine],
                    spheres.radii[mine], tolerance, min_size)
            out.append(_cached(cache, source, certify_triangles, args))
            continue
        mine = spheres.joints == prim.joint
        out.append(_cached(cache, source, certify,
                           (prim, spheres.local[mine], spheres.radii[mine], tolerance,
                            min_size)))
    return tuple(out)


def _cached(cache: ProofCache | None, source: str, prove, args: tuple) -> Enclosure:
    """``prove(*args)``, or its answer from ``cache`` (keyed by every argument)."""
    if cache is None:
        return prove(*args)
    key = digest(source, prove.__name__, *args)
    hit = cache.load("enclosure", key)
    if isinstance(hit, dict):
        with contextlib.suppress(TypeError, ValueError):
            ce = hit.get("counterexample")
            return Enclosure(**{**hit, "counterexample": tuple(ce) if ce else None})
    result = prove(*args)
    cache.store("enclosure", key, dataclasses.asdict(result))
    return result


def worst_by_link(results: tuple[Enclosure, ...]) -> dict[str, float]:
    """The largest slack of each link's geometries (m; nan where not computed)."""
    out: dict[str, float] = {}
    for r in results:
        prev = out.get(r.link, -math.inf)
        out[r.link] = math.nan if math.isnan(r.slack) or math.isnan(prev) else max(prev, r.slack)
    return out
