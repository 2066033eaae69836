"""The exact collision geometry the monitor judges with: coal through Pinocchio.

Three coal scenes share one forward kinematics per configuration, each a Pinocchio
``GeometryModel`` of the URDF's collision objects (named ``link/name``, see
:mod:`modelctl.model`) plus, where needed, the environment:

- **table**: a coal ``Halfspace`` ``z <= height`` in the base frame (the table top of the
  ``[table]`` section) against every collision object on a moving link. Objects fixed to
  the base (the base module standing on the table) are not checked: they cannot move;
- **obstacles**: each :class:`modelctl.scene.obstacle.Box` as a coal ``Box`` at its pose,
  against every collision object on a moving link;
- **self**: every pair of collision objects whose links are not neighbours. Two objects are
  on neighbouring links when one's parent joint (Pinocchio's ``parentJoint``, the joint
  that moves it) is the other's parent in the kinematic tree (``model.parents``), i.e. the
  two links are joined by one joint and touch there by construction; objects moved by the
  same joint are one rigid body and never checked. This is decided here from the Pinocchio
  model alone, independently of the guard's sphere model and its body pairs.

Each scene is evaluated by ``pinocchio.computeDistances``, whose pair loop runs in C++ and
returns the index of the pair with the smallest distance; coal's distances are signed
(negative: penetration depth). Only that one result is read back in Python per scene, so a
configuration costs one FK, three placement updates and three C++ pair loops. Distance
queries are used, not collision queries: Pinocchio's default collision requests take
coal's boolean-only path, which the project measured to miss about 1 in 10^5 penetrating
pairs; the signed distance is the quantity the monitor reports anyway.
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass

import coal
import numpy as np
import pinocchio as pin

from modelctl.model import RobotModel
from modelctl.scene.obstacle import Box


@dataclass(frozen=True)
class _Scene:
    geometry: pin.GeometryModel
    data: pin.GeometryData
    #: per collision pair: "link/name ~ link/name", "link/name ~ table", ...
    names: tuple[str, ...]

    @property
    def empty(self) -> bool:
        return not self.names


def non_neighbour_pairs(model: RobotModel) -> list[tuple[int, int]]:
    """Index pairs (a, b), a < b, of the URDF collision objects on links that are not
    neighbours (see the module docstring)."""
    objs = model.geometry.geometryObjects
    parents = model.pin.parents
    out = []
    for a in range(len(objs)):
        ja = objs[a].parentJoint
        for b in range(a + 1, len(objs)):
            jb = objs[b].parentJoint
            if ja == jb or parents[ja] == jb or parents[jb] == ja:
                continue
            out.append((a, b))
    return out


def moving_objects(model: RobotModel) -> list[int]:
    """Indices of the collision objects on links a joint moves (not fixed to the base)."""
    return [k for k, o in enumerate(model.geometry.geometryObjects) if o.parentJoint != 0]


class CollisionScene:
    """Signed distances of the table, obstacle and self pairs at a configuration."""

    def __init__(self, model: RobotModel, table_height: float | None,
                 obstacles: Sequence[Box] = ()) -> None:
        self.model = model
        objs = model.geometry.geometryObjects
        moving = moving_objects(model)
        # table
        gm = model.geometry.copy()
        gm.removeAllCollisionPairs()
        names: list[str] = []
        if table_height is not None:
            if not math.isfinite(table_height):
                raise ValueError(f"table height {table_height!r} must be a finite number (m)")
            top = coal.Halfspace(np.array([0.0, 0.0, 1.0]), float(table_height))
            t = gm.addGeometryObject(pin.GeometryObject("table", 0, pin.SE3.Identity(), top))
            for k in moving:
                gm.addCollisionPair(pin.CollisionPair(k, t))
                names.append(f"{objs[k].name} ~ table")
        self.table = _Scene(gm, pin.GeometryData(gm), tuple(names))
        # obstacles
        gm = model.geometry.copy()
        gm.removeAllCollisionPairs()
        names = []
        for box in obstacles:
            shape = coal.Box(*(float(s) for s in box.size))
            placement = pin.SE3(np.array(box.pose[:3, :3]), np.array(box.pose[:3, 3]))
            b = gm.addGeometryObject(pin.GeometryObject(f"obstacle:{box.name}", 0, placement,
                                                        shape))
            for k in moving:
                gm.addCollisionPair(pin.CollisionPair(k, b))
                names.append(f"{objs[k].name} ~ obstacle '{box.name}'")
        self.obstacles = _Scene(gm, pin.GeometryData(gm), tuple(names))
        # self
        gm = model.geometry.copy()
        gm.removeAllCollisionPairs()
        names = []
        for a, b in non_neighbour_pairs(model):
            gm.addCollisionPair(pin.CollisionPair(a, b))
            names.append(f"{objs[a].name} ~ {objs[b].name}")
        self.self = _Scene(gm, pin.GeometryData(gm), tuple(names))
        self._data = model.pin.createData()
        self._q = pin.neutral(model.pin)

    @property
    def pair_count(self) -> int:
        return len(self.table.names) + len(self.obstacles.names) + len(self.self.names)

    def place(self, q: np.ndarray) -> None:
        """Forward kinematics for model joint values ``q`` (trusted: finite, length nv)."""
        pin.forwardKinematics(self.model.pin, self._data, self.model.to_pinocchio(q, self._q))

    def closest(self, scene: _Scene) -> tuple[float, int]:
        """(smallest signed distance in m, index of its pair) of ``scene`` at the placement
        of the last :meth:`place`; (inf, -1) for a scene without pairs."""
        if scene.empty:
            return math.inf, -1
        pin.updateGeometryPlacements(self.model.pin, self._data, scene.geometry, scene.data)
        k = pin.computeDistances(scene.geometry, scene.data)
        return scene.data.distanceResults[k].min_distance, k

    def all_distances(self, scene: _Scene, q: np.ndarray) -> np.ndarray:
        """Signed distance of every pair of ``scene`` at ``q`` (tests and reports)."""
        if scene.empty:
            return np.empty(0)
        self.place(q)
        self.closest(scene)
        return np.array([r.min_distance for r in scene.data.distanceResults])
