"""Does the arm touch a station? Exact geometry (coal) with a bounding-sphere broad phase.

The broad phase runs on the compiled forward kinematics of :mod:`modelctl.safety.kernels`
(a few microseconds); coal and Pinocchio's geometry placements only for the objects whose
bounding sphere reaches a station's.

Thesis §9.1: touching the angled or the vertical station knocks it over. This is the
task's physics, judged on the *measured* configuration with the URDF's collision geometry
(never the guard's spheres). Built once; :meth:`ContactCheck.touching` is called every
cycle and runs coal only for the arm objects whose bounding sphere reaches a station's.
"""

from __future__ import annotations

import coal
import numpy as np

from modelctl.kinematics.chain import Chain
from modelctl.model import RobotModel
from modelctl.safety import kernels
from modelctl.scene.station import Station


def _bounding_radius(geom: coal.CollisionGeometry) -> tuple[np.ndarray, float]:
    """Centre (in the object's frame) and radius of a sphere enclosing ``geom``."""
    geom.computeLocalAABB()
    lo, hi = np.asarray(geom.aabb_local.min_), np.asarray(geom.aabb_local.max_)
    return (lo + hi) / 2.0, float(np.linalg.norm(hi - lo) / 2.0)


class ContactCheck:
    """Contacts between the arm's moving collision objects and the stations' boxes."""

    def __init__(self, model: RobotModel, stations: tuple[Station, ...],
                 tolerance: float = 0.0) -> None:
        self.model = model
        self.ws = model.workspace()
        geo = model.geometry
        self._arm = [k for k, o in enumerate(geo.geometryObjects) if o.parentJoint > 0]
        # each object's bounding sphere, its centre in the frame of the object's joint
        self._arm_joint = [int(geo.geometryObjects[k].parentJoint) for k in self._arm]
        self._arm_local = []
        radii = []
        for k in self._arm:
            obj = geo.geometryObjects[k]
            c, r = _bounding_radius(obj.geometry)
            self._arm_local.append(obj.placement.rotation @ c + obj.placement.translation)
            radii.append(r)
        self._arm_r = np.array(radii)
        self._stations = stations
        self._boxes: list[list[tuple[coal.Box, coal.Transform3s]]] = []
        self._spheres: list[tuple[np.ndarray, float]] = []
        for s in stations:
            items = []
            pts = []
            for b in s.boxes:
                tf = coal.Transform3s(np.ascontiguousarray(b.pose[:3, :3]),
                                      np.ascontiguousarray(b.pose[:3, 3]))
                items.append((coal.Box(*b.size), tf))
                for sx in (-1, 1):
                    for sy in (-1, 1):
                        for sz in (-1, 1):
                            pts.append(b.pose[:3, 3] + b.pose[:3, :3]
                                       @ (np.array([sx, sy, sz]) * b.half))
            pts_a = np.array(pts)
            centre = pts_a.mean(axis=0)
            self._spheres.append((centre, float(np.linalg.norm(pts_a - centre, axis=1).max())))
            self._boxes.append(items)
        self._station_c = np.array([c for c, _ in self._spheres]).reshape(-1, 3)
        self._station_r = np.array([r for _, r in self._spheres])
        # the broad phase as points and pairs of the compiled kernels: the arm objects'
        # sphere centres on their joints, the stations' on the base (joint 0); a pair's
        # limit is the two radii plus the tolerance
        n_arm, n_st = len(self._arm), len(stations)
        self._chain = kernels.pack_chain(Chain.from_model(model))
        local = np.vstack([np.array(self._arm_local).reshape(-1, 3), self._station_c])
        joints = np.array([*self._arm_joint, *([0] * n_st)], dtype=float)
        self._points = kernels.pack_points(joints, local)
        pi = np.repeat(np.arange(n_arm), n_st)
        pk = n_arm + np.tile(np.arange(n_st), n_arm)
        limit = (self._arm_r[pi] + self._station_r[pk - n_arm] + tolerance
                 if n_arm and n_st else np.zeros(0))
        self._pairs = kernels.pack_pairs(pi, pk, limit)
        self._H = np.zeros((model.pin.njoints, 12))
        geo_objects = model.geometry.geometryObjects
        self._obj_R = [np.array(geo_objects[k].placement.rotation) for k in self._arm]
        self._obj_t = [np.array(geo_objects[k].placement.translation) for k in self._arm]
        self._world = np.zeros((len(local), 3))
        self._diffs = np.zeros((len(pi), 3))
        self._gaps = np.zeros(len(pi))
        self._request = coal.CollisionRequest()
        self._request.enable_contact = True
        self._request.security_margin = tolerance
        self._result = coal.CollisionResult()

    def touching(self, q: np.ndarray, active: np.ndarray) -> list[int]:
        """Indices of the stations (where ``active``) that the arm at ``q`` touches."""
        # broad phase (compiled FK): bounding spheres of the arm objects against those of
        # the stations; a pair is near when its spheres overlap
        kernels.evaluate(np.asarray(q, dtype=float), self._chain, self._points, self._pairs,
                         self._H, self._world, self._diffs, self._gaps)
        hits: list[int] = []
        if not (self._gaps <= 0.0).any():
            return hits
        near = (self._gaps <= 0.0).reshape(len(self._arm), len(self._stations))
        H = self._H
        geo = self.model.geometry.geometryObjects
        for s in np.flatnonzero(near.any(axis=0)):
            if not active[s]:
                continue
            for row in np.flatnonzero(near[:, s]):
                k = self._arm[row]
                # the object's placement: its joint's (from the compiled FK) ∘ its own
                Hj = H[self._arm_joint[row]]
                R = Hj[:9].reshape(3, 3)
                tf = coal.Transform3s(R @ self._obj_R[row], R @ self._obj_t[row] + Hj[9:12])
                if any(self._collide(geo[k].geometry, tf, box, btf)
                       for box, btf in self._boxes[s]):
                    hits.append(int(s))
                    break
        return hits

    def _collide(self, a: coal.CollisionGeometry, ta: coal.Transform3s,
                 b: coal.CollisionGeometry, tb: coal.Transform3s) -> bool:
        self._result.clear()
        return coal.collide(a, ta, b, tb, self._request, self._result) > 0
