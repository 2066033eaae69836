"""The judge against configurations known to be safe or unsafe, checked independently.

Independent checks: the table clearance is the lowest point of each moving primitive
(cylinder / box support function on Pinocchio's placements, not coal); self and obstacle
contacts are checked with python-fcl on the same primitives; the tcp height comes from the
model's forward kinematics.
"""

from __future__ import annotations

import coal
import fcl
import numpy as np
import pinocchio as pin
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from modelctl.model import RobotModel, forward, frame_position
from modelctl.monitor.collision import moving_objects, non_neighbour_pairs
from modelctl.monitor.judge import Judge
from modelctl.scene.obstacle import Box

SAFE = np.array([0.0, -0.5, 0.5, 0.5, 0.0])
INTO_TABLE = np.array([0.0, 1.0, 0.8, 0.5, 0.0])
FOLDED_ONTO_BASE = np.array([0.0, -1.9, 1.97, 1.9, 0.0])


@pytest.fixture(scope="module")
def judge(arm: RobotModel) -> Judge:
    return Judge(arm, table_height=0.0)


def _placements(model: RobotModel, q: np.ndarray) -> list[pin.SE3]:
    data = model.pin.createData()
    gdata = pin.GeometryData(model.geometry)
    pin.updateGeometryPlacements(model.pin, data, model.geometry, gdata,
                                 model.to_pinocchio(q))
    return [pin.SE3(m) for m in gdata.oMg]


def _lowest_z(shape: object, M: pin.SE3) -> float:
    """Lowest world z of a cylinder (axis = local z) or box: its support in -z."""
    R, c = M.rotation, M.translation
    if isinstance(shape, coal.Cylinder):
        az = R[2, 2]
        return c[2] - shape.halfLength * abs(az) - shape.radius * np.sqrt(max(0.0, 1 - az * az))
    if isinstance(shape, coal.Box):
        return c[2] - float(np.abs(R[2, :]) @ shape.halfSide)
    raise AssertionError(f"unexpected shape {shape}")


def _fcl(shape: object, M: pin.SE3) -> fcl.CollisionObject:
    if isinstance(shape, coal.Cylinder):
        geom = fcl.Cylinder(shape.radius, 2 * shape.halfLength)
    else:
        geom = fcl.Box(*(2 * shape.halfSide))
    return fcl.CollisionObject(geom, fcl.Transform(M.rotation, M.translation))


def _fcl_self_contacts(model: RobotModel, q: np.ndarray) -> list[tuple[str, str]]:
    objs = model.geometry.geometryObjects
    M = _placements(model, q)
    out = []
    for a, b in non_neighbour_pairs(model):
        res = fcl.CollisionResult()
        fcl.collide(_fcl(objs[a].geometry, M[a]), _fcl(objs[b].geometry, M[b]),
                    fcl.CollisionRequest(), res)
        if res.is_collision:
            out.append((objs[a].name, objs[b].name))
    return out


def test_pairs_are_the_non_neighbouring_links_of_the_urdf(arm: RobotModel) -> None:
    objs = arm.geometry.geometryObjects
    link = [o.name.split("/")[0] for o in objs]
    joined = {frozenset((j.parent, j.child)) for j in arm.urdf.joints}
    pairs = set(non_neighbour_pairs(arm))
    for a in range(len(objs)):
        for b in range(a + 1, len(objs)):
            expected = link[a] != link[b] and frozenset((link[a], link[b])) not in joined
            assert ((a, b) in pairs) == expected, (objs[a].name, objs[b].name)
    assert [objs[k].name.split("/")[0] for k in moving_objects(arm)].count("base_link") == 0


def test_a_safe_configuration(judge: Judge) -> None:
    r = judge.judge(SAFE)
    assert r.safe and r.reason == ""
    assert r.table_clearance > 0.1 and r.self_distance > 0.05 and r.obstacle_distance == np.inf


def test_into_the_table(arm: RobotModel, judge: Judge) -> None:
    ws = arm.workspace()
    forward(arm, ws, INTO_TABLE)
    assert frame_position(arm, ws, arm.frame_id("tcp"))[2] < -0.1  # FK: tcp under the top
    r = judge.judge(INTO_TABLE)
    assert not r.safe and "~ table: penetrates" in r.reason
    lowest = min(_lowest_z(arm.geometry.geometryObjects[k].geometry, M)
                 for k, M in enumerate(_placements(arm, INTO_TABLE)) if k in moving_objects(arm))
    assert r.table_clearance == pytest.approx(lowest, abs=1e-6)


def test_folded_onto_the_base(arm: RobotModel, judge: Judge) -> None:
    r = judge.judge(FOLDED_ONTO_BASE)
    assert not r.safe and r.self_distance < 0
    contacts = _fcl_self_contacts(arm, FOLDED_ONTO_BASE)
    assert contacts, "python-fcl sees no self contact either"
    assert any(f"{a} ~ {b}" in r.reason for a, b in contacts)
    assert "base_link" in r.self_pair
    assert not _fcl_self_contacts(arm, SAFE)


def test_a_joint_beyond_its_limit(judge: Judge) -> None:
    q = SAFE.copy()
    q[0] = 3.1416 + 0.01
    r = judge.judge(q)
    assert not r.safe and r.reason == "joint1 = 3.1516 outside its limits [-3.1416, 3.1416]"
    q[0] = 3.1416 + 0.0005  # within the 1 mrad tolerance
    assert judge.judge(q).safe


def test_a_jump_faster_than_the_velocity_limit(arm: RobotModel, judge: Judge) -> None:
    v = np.full(arm.nv, np.nan)
    v[1] = arm.velocity_limit[1] * 1.04
    assert judge.judge(SAFE, v).safe  # within the 5 % tolerance
    v[1] = arm.velocity_limit[1] * 1.2
    r = judge.judge(SAFE, v)
    assert not r.safe and "joint2 commanded at" in r.reason


def test_inside_an_obstacle_box(arm: RobotModel) -> None:
    ws = arm.workspace()
    forward(arm, ws, SAFE)
    tcp = frame_position(arm, ws, arm.frame_id("tcp"))
    pose = np.eye(4)
    pose[:3, 3] = tcp
    inside = Box("station A", pose, np.array([0.1, 0.1, 0.1]))
    assert inside.signed_distance(tcp[None])[0] < 0
    r = Judge(arm, table_height=0.0, obstacles=[inside]).judge(SAFE)
    assert not r.safe and "obstacle 'station A'" in r.reason and r.obstacle_distance < 0
    pose[:3, 3] = tcp + np.array([0.0, 0.3, 0.0])
    beside = Box("station B", pose, np.array([0.1, 0.1, 0.1]))
    r = Judge(arm, table_height=0.0, obstacles=[beside]).judge(SAFE)
    # the tcp is a point of the fingers: the geometry is at most its distance from the box
    assert 0 < r.obstacle_distance <= beside.signed_distance(tcp[None])[0] + 1e-9


def test_table_height_from_the_configuration(arm: RobotModel) -> None:
    low, high = Judge(arm, table_height=-0.05), Judge(arm, table_height=0.05)
    assert low.judge(SAFE).table_clearance == pytest.approx(
        high.judge(SAFE).table_clearance + 0.1, abs=1e-9)


@settings(max_examples=60)
@given(st.lists(st.floats(-1.0, 1.0), min_size=5, max_size=5))
def test_exact_against_independent_checks(arm: RobotModel, judge: Judge, u: list[float]) -> None:
    q = np.where(np.isfinite(arm.upper), arm.upper, np.pi) * np.array(u)
    r = judge.judge(q)
    M = _placements(arm, q)
    objs = arm.geometry.geometryObjects
    lowest = min(_lowest_z(objs[k].geometry, M[k]) for k in moving_objects(arm))
    assert r.table_clearance == pytest.approx(lowest, abs=1e-6)
    if abs(r.self_distance) > 1e-5:
        assert (r.self_distance < 0) == bool(_fcl_self_contacts(arm, q))
