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

import math
from dataclasses import dataclass

import numpy as np

from modelctl.model import RobotModel
from modelctl.safety.geometry import Primitive, primitives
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
    others are split into four at their edge midpoints, down to ``min_size``.
    """
    centres = np.asarray(centres, dtype=float).reshape(-1, 3)
    radii = np.asarray(radii, dtype=float)
    if centres.shape[0] == 0:
        return Enclosure(name, link, kind, "no spheres", 0, math.inf, math.inf, 0)
    tris = np.asarray(triangles, dtype=float)
    f_vertices = depth_function(tris.reshape(-1, 3), centres, radii)
    k = int(np.argmax(f_vertices))
    best, best_point = float(f_vertices[k]), tris.reshape(-1, 3)[k]
    settled_bound = open_bound = -math.inf
    evaluated = 0
    while tris.shape[0]:
        evaluated += tris.shape[0]
        g = tris.mean(axis=1)
        rho = np.sqrt(((tris - g[:, None, :]) ** 2).sum(axis=2)).max(axis=1)
        f_g = depth_function(g, centres, radii)
        j = int(np.argmax(f_g))
        if f_g[j] > best:
            best, best_point = float(f_g[j]), g[j]
        upper = f_g + rho
        settled = (upper <= best + tolerance) & ((upper <= 0.0) | (best > OUTSIDE))
        if settled.any():
            settled_bound = max(settled_bound, float(upper[settled].max()))
        tris, upper = tris[~settled], upper[~settled]
        if not tris.shape[0]:
            break
        if float(rho[~settled].max()) < min_size or 4 * tris.shape[0] > MAX_OPEN:
            open_bound = float(upper.max())
            break
        a, b, c = tris[:, 0], tris[:, 1], tris[:, 2]
        ab, bc, ca = (a + b) / 2, (b + c) / 2, (c + a) / 2
        tris = np.concatenate([np.stack(x, axis=1) for x in
                               ((a, ab, ca), (ab, b, bc), (ca, bc, c), (ab, bc, ca))])
    bound = max(best, settled_bound, open_bound)
    if best > OUTSIDE:
        status = "not enclosed"
        example: tuple[float, float, float] | None = tuple(float(v) for v in best_point)  # type: ignore[assignment]
    else:
        status = "enclosed" if bound <= 0.0 else "uncertain"
        example = None
    return Enclosure(name, link, kind, status, int(centres.shape[0]), best, bound, evaluated,
                     example)


def check_enclosure(model: RobotModel, spheres: SphereModel, tolerance: float = TOLERANCE,
                    min_size: float = MIN_SIZE) -> tuple[Enclosure, ...]:
    """The certificate of every collision geometry of ``model`` against its body's spheres."""
    prims = {p.index: p for p in primitives(model)}
    meshes = {s.index: s for s in surfaces(model) if s.kind == "mesh"}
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
            out.append(certify_triangles(surf.name, surf.link, "mesh", surf.triangles,
                                         spheres.local[mine], spheres.radii[mine], tolerance,
                                         min_size))
            continue
        mine = spheres.joints == prim.joint
        out.append(certify(prim, spheres.local[mine], spheres.radii[mine], tolerance,
                           min_size))
    return tuple(out)


def worst_by_link(results: tuple[Enclosure, ...]) -> dict[str, float]:
    """The largest slack of each link's geometries (m; nan where not computed)."""
    out: dict[str, float] = {}
    for r in results:
        prev = out.get(r.link, -math.inf)
        out[r.link] = math.nan if math.isnan(r.slack) or math.isnan(prev) else max(prev, r.slack)
    return out
