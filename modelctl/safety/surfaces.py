"""Collision elements of a model as triangle surfaces, in the frame of their parent joint.

The sphere fitter (:mod:`.fitting`) and the enclosure certificate of meshes
(:mod:`.enclosure`) work on triangles: a mesh (coal's BVH, as Pinocchio loads it) gives its
own, scaled and placed; a box its 12 faces; a cylinder the faces of a circumscribed prism
(every point of the cylinder lies inside it, so enclosing the prism encloses the cylinder).
A sphere element needs no triangles: it is its own best cover.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import coal
import numpy as np

from modelctl.model import RobotModel

#: sides of the prism circumscribed about a cylinder
PRISM_SIDES = 32


@dataclass(frozen=True, eq=False)
class Surface:
    name: str                      # "link/name"
    link: str
    joint: int                     # parent joint in the model
    index: int                     # index in model.geometry
    kind: str                      # "mesh", "box", "cylinder", "sphere", or coal's class
    triangles: np.ndarray          # (T, 3, 3) in the joint frame (empty for a sphere)
    #: for a sphere element: (centre in the joint frame, radius)
    ball: tuple[np.ndarray, float] | None = None


def _mesh_triangles(geom: object) -> np.ndarray:
    vertices = np.asarray(geom.vertices(), dtype=float)           # type: ignore[attr-defined]
    idx = np.empty((geom.num_tris, 3), dtype=int)                  # type: ignore[attr-defined]
    for k in range(geom.num_tris):                                 # type: ignore[attr-defined]
        t = geom.tri_indices(k)                                    # type: ignore[attr-defined]
        idx[k] = (t[0], t[1], t[2])
    return vertices[idx]


def _box_triangles(half: np.ndarray) -> np.ndarray:
    corners = np.array([[sx, sy, sz] for sx in (-1, 1) for sy in (-1, 1) for sz in (-1, 1)],
                       float) * half
    faces = []
    for axis in range(3):
        for sign in (-1, 1):
            quad = [i for i in range(8) if (corners[i, axis] > 0) == (sign > 0)]
            a, b, c, d = quad          # bits order: two free axes vary
            faces += [(a, b, d), (a, d, c)]
    return corners[np.array(faces)]


def _prism_triangles(radius: float, half_length: float, sides: int = PRISM_SIDES) -> np.ndarray:
    r = radius / math.cos(math.pi / sides)          # circumscribed polygon
    ang = 2.0 * math.pi * np.arange(sides) / sides
    ring = np.stack([r * np.cos(ang), r * np.sin(ang)], axis=1)
    top = np.column_stack([ring, np.full(sides, half_length)])
    bottom = np.column_stack([ring, np.full(sides, -half_length)])
    tris = []
    for i in range(sides):
        j = (i + 1) % sides
        tris += [(bottom[i], bottom[j], top[j]), (bottom[i], top[j], top[i]),
                 ((0.0, 0.0, half_length), top[i], top[j]),
                 ((0.0, 0.0, -half_length), bottom[j], bottom[i])]
    return np.array(tris, dtype=float)


def surfaces(model: RobotModel) -> tuple[Surface, ...]:
    """Every collision element of ``model`` as a :class:`Surface`."""
    out = []
    for k, obj in enumerate(model.geometry.geometryObjects):
        geom = obj.geometry
        R, t = np.array(obj.placement.rotation), np.array(obj.placement.translation)
        ball = None
        if isinstance(geom, coal.BVHModelBase):
            kind, local = "mesh", _mesh_triangles(geom) * np.asarray(obj.meshScale)
        elif isinstance(geom, coal.Box):
            kind, local = "box", _box_triangles(np.array(geom.halfSide))
        elif isinstance(geom, coal.Cylinder):
            kind, local = "cylinder", _prism_triangles(float(geom.radius),
                                                       float(geom.halfLength))
        elif isinstance(geom, coal.Sphere):
            kind, local = "sphere", np.zeros((0, 3, 3))
            ball = (t.copy(), float(geom.radius))
        else:
            raise TypeError(f"{obj.name}: collision geometry {type(geom).__name__} is not "
                            "supported; use a mesh, box, cylinder or sphere")
        tris = local @ R.T + t
        out.append(Surface(obj.name, obj.name.split("/", 1)[0], int(obj.parentJoint), k, kind,
                           tris, ball))
    return tuple(out)


def subdivide(triangles: np.ndarray, max_edge: float) -> np.ndarray:
    """Split triangles (T, 3, 3) into four at their edge midpoints until no edge exceeds
    ``max_edge``; returns the vertices of the result (N, 3)."""
    points = [triangles.reshape(-1, 3)]
    tris = triangles
    while tris.shape[0]:
        edges = np.linalg.norm(tris - np.roll(tris, 1, axis=1), axis=2).max(axis=1)
        tris = tris[edges > max_edge]
        if not tris.shape[0]:
            break
        a, b, c = tris[:, 0], tris[:, 1], tris[:, 2]
        ab, bc, ca = (a + b) / 2, (b + c) / 2, (c + a) / 2
        points.append(np.concatenate([ab, bc, ca]))
        tris = np.concatenate([np.stack(x, axis=1) for x in
                               ((a, ab, ca), (ab, b, bc), (ca, bc, c), (ab, bc, ca))])
    return np.unique(np.concatenate(points), axis=0)
