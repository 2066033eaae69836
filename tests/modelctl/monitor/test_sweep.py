"""The motion bound between judged commands: the reach bound, the closed form and the
conservative advancement, checked against point displacements and dense sampling."""

from __future__ import annotations

import coal
import numpy as np
import pinocchio as pin
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from modelctl.model import RobotModel
from modelctl.monitor.judge import Judge
from modelctl.monitor.sweep import MotionBound, reach_matrix
from modelctl.scene.obstacle import Box

QA = np.array([-0.8, 0.0, 0.0, 0.0, 0.0])
QB = np.array([0.8, 0.0, 0.0, 0.0, 0.0])


def _station(xyz: tuple[float, float, float]) -> Box:
    pose = np.eye(4)
    pose[:3, 3] = xyz
    return Box("station", pose, np.array([0.1, 0.1, 0.1]))


def _minima(judge: Judge, q: np.ndarray) -> np.ndarray:
    r = judge.judge(q)
    return np.array([r.table_clearance, r.obstacle_distance, r.self_distance])


def _points(shape: object) -> np.ndarray:
    """Points of the primitive's surface in its own frame (corners / rim points)."""
    if isinstance(shape, coal.Box):
        h = shape.halfSide
        return np.array([[sx * h[0], sy * h[1], sz * h[2]] for sx in (-1, 1) for sy in (-1, 1)
                         for sz in (-1, 1)])
    a = np.linspace(0, 2 * np.pi, 8, endpoint=False)
    ring = np.c_[shape.radius * np.cos(a), shape.radius * np.sin(a)]
    return np.vstack([np.c_[ring, np.full(8, z)] for z in (-shape.halfLength, shape.halfLength)])


def _world_points(model: RobotModel, q: np.ndarray) -> list[np.ndarray]:
    data = model.pin.createData()
    gdata = pin.GeometryData(model.geometry)
    pin.updateGeometryPlacements(model.pin, data, model.geometry, gdata, model.to_pinocchio(q))
    return [_points(o.geometry) @ M.rotation.T + M.translation
            for o, M in zip(model.geometry.geometryObjects, gdata.oMg, strict=True)]


@settings(max_examples=60)
@given(st.lists(st.floats(-1.0, 1.0), min_size=5, max_size=5),
       st.lists(st.floats(-0.3, 0.3), min_size=5, max_size=5))
def test_reach_bounds_every_point_displacement(arm: RobotModel, u: list[float],
                                               dq: list[float]) -> None:
    q = np.array(u) * 1.9
    step = np.array(dq)
    travel = reach_matrix(arm) @ np.abs(step)
    before, after = _world_points(arm, q), _world_points(arm, q + step)
    for k, (a, b) in enumerate(zip(before, after, strict=True)):
        assert np.linalg.norm(b - a, axis=1).max() <= travel[k] + 1e-9


def test_small_steps_are_certified_by_the_closed_form(arm: RobotModel) -> None:
    judge = Judge(arm, table_height=0.0, obstacles=[_station((0.6, 0.0, 0.268))])
    sweep = MotionBound(judge.scene)
    qb = QA + np.array([0.005, -0.004, 0.004, 0.0, 0.01])
    r = sweep.check(QA, _minima(judge, QA), qb, _minima(judge, qb))
    assert r.safe and r.evaluations == 0


def test_a_motion_through_a_station_between_safe_targets(arm: RobotModel) -> None:
    judge = Judge(arm, table_height=0.0, obstacles=[_station((0.6, 0.0, 0.268))])
    assert judge.judge(QA).safe and judge.judge(QB).safe and not judge.judge(0 * QA).safe
    sweep = MotionBound(judge.scene)
    r = sweep.check(QA, _minima(judge, QA), QB, _minima(judge, QB))
    assert not r.safe and "passes through contact" in r.reason and "obstacle 'station'" in r.reason
    assert r.at is not None and judge.judge(r.at).obstacle_distance <= 1e-4 + 1e-6  # coal: 1e-6
    # the contact it found is the first one on the way: dense samples before it are free
    s_found = (r.at[0] - QA[0]) / (QB[0] - QA[0])
    for s in np.linspace(0, s_found, 50)[:-1]:
        assert judge.judge(QA + s * (QB - QA)).obstacle_distance > 0


def test_a_wide_motion_that_misses_everything(arm: RobotModel) -> None:
    judge = Judge(arm, table_height=0.0, obstacles=[_station((-0.6, 0.0, 0.268))])
    sweep = MotionBound(judge.scene)
    r = sweep.check(QA, _minima(judge, QA), QB, _minima(judge, QB))
    assert r.safe and r.evaluations > 0  # needed the advancement, and certified
    for s in np.linspace(0, 1, 200):
        assert judge.judge(QA + s * (QB - QA)).safe


def test_evaluation_cap_fails_safe(arm: RobotModel) -> None:
    judge = Judge(arm, table_height=0.0, obstacles=[_station((-0.6, 0.0, 0.268))])
    sweep = MotionBound(judge.scene, max_evaluations=1)
    r = sweep.check(QA, _minima(judge, QA), QB, _minima(judge, QB))
    assert not r.safe and "could not be certified in 1 exact checks" in r.reason


def test_bad_settings(arm: RobotModel) -> None:
    judge = Judge(arm, table_height=0.0)
    with pytest.raises(ValueError):
        MotionBound(judge.scene, resolution=0.0)
    with pytest.raises(ValueError):
        MotionBound(judge.scene, max_evaluations=0)
