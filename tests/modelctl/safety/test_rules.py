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
