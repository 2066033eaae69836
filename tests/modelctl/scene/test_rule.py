"""A station as a guard rule: its margin against an independent sphere–box computation,
its linearisation against finite differences, and the guard keeping the arm out."""

from __future__ import annotations

import numpy as np
import pytest

from modelctl.config import load_config
from modelctl.model import RobotModel
from modelctl.resources import ARM_URDF, shipped_urdf
from modelctl.safety.guard import SafetyGuard
from modelctl.scene.rule import StationRule
from modelctl.scene.scene import Scene, scene_path_for
from tests.modelctl.scene.test_distance import closest_point_distance


@pytest.fixture(scope="module")
def setup():
    model = RobotModel.from_urdf(shipped_urdf(ARM_URDF))
    config = load_config(model.urdf.path)
    scene = Scene.load(scene_path_for(model.urdf.path), config.safety.table.height)
    base = SafetyGuard.from_config(model, config)
    rules = [StationRule(s, base.spheres, len(base.state.table_points), scene.station_margin)
             for s in scene.stations]
    guard = SafetyGuard.from_config(model, config, extra_rules=rules)
    return model, guard, rules, scene


def test_the_margin_is_the_closest_sphere_to_any_box(setup):
    model, guard, rules, scene = setup
    rng = np.random.default_rng(3)
    for _ in range(20):
        q = rng.uniform(model.lower * 0.6, model.upper * 0.6)
        state = guard.state.evaluate(q, q, 0.01)
        sp = guard.spheres
        for rule, station in zip(rules, scene.stations, strict=True):
            ref = np.inf
            for k in np.flatnonzero(sp.moving):
                d = min(closest_point_distance(state.points[k], b) for b in station.boxes)
                ref = min(ref, d - sp.radii[k] - scene.station_margin)
            for p in state.table_points:
                d = min(closest_point_distance(p, b) for b in station.boxes)
                ref = min(ref, d - scene.station_margin)
            assert rule.margin(state) == pytest.approx(ref, abs=1e-12)


def test_the_rows_are_the_first_order_change_of_the_margins(setup):
    model, guard, rules, _scene = setup
    # over the flat station, off its mid-plane (where two clamps are equally near and the
    # smallest distance has a kink)
    q = np.array([0.48, -0.6, 0.0, 1.6, 0.2])
    rule = rules[0]
    state = guard.state.evaluate(q, q, 0.01)
    G, h = np.zeros((rule.rows, model.nv)), np.zeros(rule.rows)
    rule.linearize(state, G, h, 0.0)
    base = rule._evaluate(state).copy()
    eps = 1e-6
    for j in range(model.nv):
        dq = np.zeros(model.nv)
        dq[j] = eps
        moved = rule._evaluate(guard.state.evaluate(q + dq, q, 0.01)).copy()
        # G dq <= h  <=>  -(dm/dq) dq <= m
        np.testing.assert_allclose(-(moved - base) / eps, G[:, j], atol=1e-4)
    np.testing.assert_allclose(h, base)


def test_the_guard_refuses_a_cutter_pushed_into_a_clamp(setup):
    _model, guard, _rules, _scene = setup
    q = np.array([0.55, -0.52, 0.0, 1.66, 0.0])   # the cutter at the flat station's red wire
    assert guard.check(q, q, 0.01).status.value == "accepted"
    deeper = q + np.array([0.0, 0.06, 0.0, 0.0, 0.0])  # the shoulder pitches down: into the plate
    v = guard.check(deeper, deeper, 0.01)
    assert v.status.value in ("rejected_rule", "rejected_table")
