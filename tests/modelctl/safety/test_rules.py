"""Each rule: its margin, its linearisation, and a user-added rule composing with the rest."""

from __future__ import annotations

import numpy as np
import pytest
from hypothesis import given
from hypothesis import strategies as st

from modelctl.safety.guard import SafetyGuard
from modelctl.safety.rules import Rule, SelfCollision, TableTop
from modelctl.safety.state import SafetyState
from modelctl.safety.verdict import Status

DT = 0.01


configs = st.tuples(st.floats(-3.0, 3.0), st.floats(-1.9, 1.9), st.floats(-1.9, 1.9),
                    st.floats(-1.9, 1.9), st.floats(-3.0, 3.0)).map(np.array)


@pytest.fixture(scope="module")
def module_guard(arm, arm_config) -> SafetyGuard:
    return SafetyGuard.from_config(arm, arm_config, qp=False)


@given(q=configs, direction=st.tuples(*[st.floats(-1, 1)] * 5).map(np.array))
def test_linearisations_predict_the_margins(module_guard, q, direction):
    """Rows G dq <= h of the table and sphere rules match their margins to first order."""
    guard, eps = module_guard, 1e-6
    for rule in guard.rules:
        if not rule.rows:
            continue
        s = guard.state.evaluate(q, q, DT)
        G, h = np.zeros((rule.rows, 5)), np.zeros(rule.rows)
        rule.linearize(s, G, h, 0.0)
        if isinstance(rule, SelfCollision):
            before = s.pair_margins[rule.active].copy()
            after = guard.state.evaluate(q + eps * direction, q, DT).pair_margins[rule.active]
        else:
            assert isinstance(rule, TableTop)
            before = rule._margins(s).copy()
            after = rule._margins(guard.state.evaluate(q + eps * direction, q, DT))
        np.testing.assert_allclose(h, before, atol=1e-12)
        # margin + d(margin) >= 0 is linearised as -G dq <= h: d(margin) = -G dq
        np.testing.assert_allclose(after - before, -G @ (eps * direction), atol=1e-9)
    if isinstance(guard.rules[-1], SelfCollision):
        worst = np.sort(guard.state.evaluate(q, q, DT).pair_margins)[: guard.rules[-1].rows]
        np.testing.assert_allclose(np.sort(before), worst, atol=1e-12)   # the closest pairs


def test_box_rules_give_their_bounds_as_inequalities(guard, arm):
    q = np.array([0.1, -0.2, 0.3, 0.4, 0.5])
    s = guard.state.evaluate(q, q, DT)
    limits, velocity = guard.rules[0], guard.rules[1]
    G, h = limits.inequalities(s)
    assert G.shape == (10, 5)
    dq = np.zeros(5)
    dq[2] = arm.upper[2] - 0.01 - q[2] + 1e-3          # just beyond the soft limit
    assert np.any(G @ dq > h)
    G, h = velocity.inequalities(s)
    assert np.all(G @ (0.9 * arm.velocity_limit * DT) <= h)
    assert np.any(G @ (1.1 * arm.velocity_limit * DT) > h)


class Wall(Rule):
    """A user's rule: the cutter tip must stay on this side of the plane y = y_max."""

    name = "wall"
    status = Status.REJECTED_RULE
    rows = 1

    def __init__(self, y_max: float, point: int) -> None:
        self.y_max, self.point = y_max, point

    def margin(self, state: SafetyState) -> float:
        return self.y_max - float(state.table_points[self.point, 1])

    def linearize(self, state, G, h, tighten):
        state.ensure_jacobians()
        G[0] = state.table_jacobians[self.point, 1]
        h[0] = self.margin(state) - tighten


def _swing(guard: SafetyGuard, cutter: int, cycles: int = 150) -> float:
    """Turn the base 0.004 rad per cycle (0.6 rad in all); return the cutter tip's final y."""
    q = np.array([0.0, -0.9, 1.2, 0.3, 0.0])
    for _ in range(cycles):
        out, v = guard.filter(q, q + np.array([0.004, 0.0, 0.0, 0.0, 0.0]), DT)
        assert v.ok or np.array_equal(out, q)
        q = out.copy()
    return float(guard.state.evaluate(q, q, DT).table_points[cutter, 1])


@pytest.mark.parametrize("qp", [False, True])
def test_a_user_rule_composes_without_touching_the_others(arm, arm_config, qp):
    base = SafetyGuard.from_config(arm, arm_config, qp=qp)
    cutter = base.state.table_points.shape[0] - 1      # points: tcp, cutter_tip
    points = tuple(arm.frame_id(n) for n in arm_config.safety.table.points)
    walled = SafetyGuard(arm, [*base.rules, Wall(0.2, cutter)], base.spheres, points,
                         base.settings)
    assert _swing(base, cutter) > 0.3                  # nothing stops it without the wall
    y = _swing(walled, cutter)
    assert 0.19 < y <= 0.2 + 1e-9                      # it reached the wall and stopped there
    assert walled.verdict.rule_names[-1] == "wall"


def test_extra_rules_from_config_take_part_in_the_qp(arm, arm_config):
    """``from_config(extra_rules=...)`` appends a rule after the built-ins; with the QP on,
    its rows enter the projection and the base swing slides along the wall instead of
    stopping dead at it."""
    plain = SafetyGuard.from_config(arm, arm_config, qp=True)
    cutter = plain.state.table_points.shape[0] - 1
    wall = Wall(0.2, cutter)
    g = SafetyGuard.from_config(arm, arm_config, qp=True, extra_rules=[wall])
    assert g.rules[-1] is wall
    assert [r.name for r in g.rules[:-1]] == [r.name for r in plain.rules]
    assert g.projection.m == plain.projection.m + 1
    q = np.array([0.0, -0.9, 1.2, 0.3, 0.0])
    statuses = set()
    for _ in range(150):
        out, v = g.filter(q, q + np.array([0.004, 0.0, 0.0, 0.0, 0.0]), DT)
        statuses.add(v.status)
        assert v.ok or np.array_equal(out, q)
        q = out.copy()
    assert Status.PROJECTED in statuses
    assert g.projection._G_rows[-1][0] is wall
    y = float(g.state.evaluate(q, q, DT).table_points[cutter, 1])
    assert 0.19 < y <= 0.2 + 1e-9


def test_state_matches_pinocchio(arm, guard):
    """The compiled kinematics (points, Jacobians) against Pinocchio's frames."""
    import pinocchio as pin

    data = arm.pin.createData()
    rng = np.random.default_rng(3)
    s = guard.state
    frames = [arm.frame_id(n) for n in ("tcp",)]
    for _ in range(20):
        q = rng.uniform(arm.lower, arm.upper)
        s.evaluate(q, q, DT)
        s.ensure_jacobians()
        pin.forwardKinematics(arm.pin, data, q)
        pin.computeJointJacobians(arm.pin, data, q)
        pin.updateFramePlacements(arm.pin, data)
        for k, (j, local) in enumerate(zip(s.point_joints, s.point_local, strict=True)):
            np.testing.assert_allclose(s.points[k], data.oMi[int(j)].act(local), atol=1e-12)
        tcp = data.oMf[frames[0]].translation
        np.testing.assert_allclose(s.table_points[0], tcp, atol=1e-12)
        J = pin.getFrameJacobian(arm.pin, data, frames[0], pin.LOCAL_WORLD_ALIGNED)[:3]
        np.testing.assert_allclose(s.table_jacobians[0], J, atol=1e-12)
