"""The knock-over check against a reference that uses no broad phase at all: Pinocchio's
placements of every arm collision object and coal against every box of every station."""

from __future__ import annotations

import coal
import numpy as np
import pinocchio as pin

from modelctl.model import RobotModel
from modelctl.resources import ARM_URDF, shipped_urdf
from modelctl.scene.contact import ContactCheck
from modelctl.scene.scene import Scene, scene_path_for


def _reference(model: RobotModel, ws, stations, q: np.ndarray) -> list[int]:
    pin.forwardKinematics(model.pin, ws.data, model.to_pinocchio(q, ws.q_pin))
    pin.updateGeometryPlacements(model.pin, ws.data, model.geometry, ws.geometry_data)
    req, res = coal.CollisionRequest(), coal.CollisionResult()
    hits = []
    for s, station in enumerate(stations):
        touched = False
        for k, obj in enumerate(model.geometry.geometryObjects):
            if obj.parentJoint == 0:
                continue
            M = ws.geometry_data.oMg[k]
            ta = coal.Transform3s(M.rotation, M.translation)
            for b in station.boxes:
                tb = coal.Transform3s(np.ascontiguousarray(b.pose[:3, :3]),
                                      np.ascontiguousarray(b.pose[:3, 3]))
                res.clear()
                if coal.collide(obj.geometry, ta, coal.Box(*b.size), tb, req, res) > 0:
                    touched = True
        if touched:
            hits.append(s)
    return hits


def test_touching_matches_the_reference_on_and_near_contact() -> None:
    model = RobotModel.from_urdf(shipped_urdf(ARM_URDF))
    scene = Scene.load(scene_path_for(model.urdf.path), 0.0)
    check = ContactCheck(model, scene.stations)
    ws = model.workspace()
    active = np.ones(len(scene.stations), dtype=bool)
    rng = np.random.default_rng(7)
    lo, hi = np.asarray(model.lower), np.asarray(model.upper)
    touching = 0
    samples = list(rng.uniform(lo, hi, size=(800, model.nv)))
    # near a contact: small perturbations of sampled configurations that touch a station
    for q in samples[:800]:
        if _reference(model, ws, scene.stations, q):
            samples += list(np.clip(q + rng.normal(0, 0.02, size=(20, model.nv)), lo, hi))
    for q in samples:
        want = _reference(model, ws, scene.stations, q)
        assert check.touching(q, active) == want, q
        touching += bool(want)
    assert touching > 50      # the comparison saw many contacts, not only free space
