"""Collision primitives of a model, in the frame of the joint that moves them.

A :class:`Primitive` is one URDF ``<collision>`` element (cylinder, box or sphere) with its
placement relative to its parent joint, as Pinocchio's GeometryModel stores it, plus the
few geometric queries the sphere model needs: the main axis and cross-section radius,
the circumradius, a bounding box, and an inside test.
"""

from __future__ import annotations

from dataclasses import dataclass

import coal
import numpy as np

from modelctl.errors import ConfigError
from modelctl.model import RobotModel


@dataclass(frozen=True, eq=False)
class Primitive:
    name: str                     # "link/name"
    link: str
    joint: int                    # index of the parent joint in the model
    index: int                    # index in model.geometry
    kind: str                     # "cylinder", "box" or "sphere"
    #: cylinder: (radius, half length); box: half extents (x, y, z); sphere: (radius,)
    size: tuple[float, ...]
    rotation: np.ndarray          # (3, 3) primitive frame -> joint frame
    translation: np.ndarray       # (3,) primitive origin in the joint frame

    # -- shape in its own frame ------------------------------------------------------
    def half_extents(self) -> np.ndarray:
        """Half sizes of the bounding box in the primitive frame."""
        if self.kind == "cylinder":
            r, hl = self.size
            return np.array([r, r, hl])
        if self.kind == "box":
            return np.array(self.size)
        return np.full(3, self.size[0])

    def axis(self) -> tuple[np.ndarray, float, float]:
        """(unit axis in the primitive frame, half length, cross-section radius).

        The axis is the cylinder's axis, or the box's longest side; the cross-section
        radius encloses every cross-section (box: half diagonal of the other two sides).
        """
        if self.kind == "cylinder":
            r, hl = self.size
            return np.array([0.0, 0.0, 1.0]), hl, r
        if self.kind == "box":
            h = np.array(self.size)
            k = int(np.argmax(h))
            others = np.delete(h, k)
            axis = np.zeros(3)
            axis[k] = 1.0
            return axis, float(h[k]), float(np.hypot(*others))
        return np.array([0.0, 0.0, 1.0]), 0.0, self.size[0]

    def circumradius(self) -> float:
        """Radius of the smallest sphere about the primitive's centre that encloses it."""
        if self.kind == "cylinder":
            return float(np.hypot(*self.size))
        if self.kind == "box":
            return float(np.linalg.norm(self.size))
        return self.size[0]

    def contains(self, points: np.ndarray) -> np.ndarray:
        """Mask of points (N, 3), given in the primitive frame, inside the solid."""
        if self.kind == "cylinder":
            r, hl = self.size
            return (np.hypot(points[:, 0], points[:, 1]) <= r) & (np.abs(points[:, 2]) <= hl)
        if self.kind == "box":
            return np.all(np.abs(points) <= np.array(self.size), axis=1)
        return np.linalg.norm(points, axis=1) <= self.size[0]

    def to_joint(self, points: np.ndarray) -> np.ndarray:
        """Points (N, 3) from the primitive frame to the joint frame."""
        return points @ self.rotation.T + self.translation


def _kind_and_size(geom: object) -> tuple[str, tuple[float, ...]] | None:
    if isinstance(geom, coal.Cylinder):
        return "cylinder", (float(geom.radius), float(geom.halfLength))
    if isinstance(geom, coal.Box):
        return "box", tuple(float(v) for v in geom.halfSide)
    if isinstance(geom, coal.Sphere):
        return "sphere", (float(geom.radius),)
    return None


def primitives(model: RobotModel) -> tuple[Primitive, ...]:
    """Every collision element of the model that is a cylinder, box or sphere."""
    out = []
    for k, obj in enumerate(model.geometry.geometryObjects):
        ks = _kind_and_size(obj.geometry)
        if ks is None:
            continue
        out.append(Primitive(name=obj.name, link=obj.name.split("/", 1)[0],
                             joint=int(obj.parentJoint), index=k, kind=ks[0], size=ks[1],
                             rotation=np.array(obj.placement.rotation),
                             translation=np.array(obj.placement.translation)))
    return tuple(out)


def find_primitive(model: RobotModel, name: str, where: str) -> Primitive:
    """The primitive called ``name`` ("link/name"), or a ConfigError naming ``where``."""
    prims = {p.name: p for p in primitives(model)}
    if name in prims:
        return prims[name]
    names = [o.name for o in model.geometry.geometryObjects]
    if name in names:
        raise ConfigError(f"{where}: geometry '{name}' is a mesh; the sphere model covers "
                          "cylinders, boxes and spheres (give explicit centres instead)")
    raise ConfigError(f"{where}: {model.urdf.path} has no collision geometry '{name}'; "
                      f"known: {', '.join(names)}")
