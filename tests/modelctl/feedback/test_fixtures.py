"""The fixtures push the stylus the way that grows the margin they answer to: for every
rule, moving the stylus a little along the force grows that rule's margin, evaluated
exactly at the moved configuration (finite differences, not the linearisation)."""

from __future__ import annotations

import numpy as np
import pytest

from hardware.masters.omni_ranges import HOME
from modelctl.feedback.fixtures import MarginFixtures
from modelctl.feedback.settings import FeedbackSettings
from modelctl.kinematics.omni import jacobian
from modelctl.loop.session import SessionOptions, build_session
from modelctl.seams import DEADMAN, MasterState, SlaveState


@pytest.fixture(scope="module")
def session():
    with build_session(SessionOptions(run_dir=None, feedback=True)) as s:
        yield s


def _near(rule, state, rng, lo, hi, influence, n=4000):
    """Configurations where ``rule``'s margin is inside its influence, not violated."""
    out = []
    for q in rng.uniform(lo, hi, size=(n, len(lo))):
        m = rule.margin(state.evaluate(q, q, 0.01))
        if 0.1 * influence < m < 0.9 * influence:
            out.append(q)
        if len(out) >= 12:
            break
    return out


@pytest.mark.parametrize("rule_name", ["table", "self_collision", "joint_limits",
                                       "station:"])
def test_the_force_grows_the_margin_it_answers_to(session, rule_name) -> None:
    law = session.loop.p.feedback
    guard = session.loop.p.guard
    rules = [r for r in guard.rules if r.name.startswith(rule_name)]
    assert rules, rule_name
    model = session.model
    state = law.state
    rng = np.random.default_rng(11)
    lo, hi = np.asarray(model.lower) * 0.95, np.asarray(model.upper) * 0.95
    checked = 0
    for rule in rules:
        fixtures = MarginFixtures([rule], FeedbackSettings(enabled=True), model.nv)
        (fx,) = fixtures.fixtures
        for q in _near(rule, state, rng, lo, hi, fx.influence):
            theta = np.array(HOME, dtype=float) + rng.uniform(-0.15, 0.15, 6)
            ms = MasterState(0.0, theta, DEADMAN)
            slave = SlaveState(0.0, q.copy(), q.copy(), np.inf, lo, hi)
            assert law.map.update(ms, slave)
            f = np.zeros(3)
            fixtures.add(state.evaluate(q, q, 0.01), law.map, f)
            if not np.linalg.norm(f) > 0:
                continue        # the master cannot push along the margin's gradient here
            m0 = rule.margin(state.evaluate(q, q, 0.01))
            # the stylus moves 0.5 mm along the force; the armature and the arm follow
            dtheta = np.linalg.solve(jacobian(theta[:3]), 5e-4 * f / np.linalg.norm(f))
            dq = law.map.A_arm @ dtheta
            m1 = rule.margin(state.evaluate(q + dq, q + dq, 0.01))
            assert m1 > m0, (rule.name, q.tolist(), m0, m1)
            checked += 1
    assert checked >= 3, f"too few configurations near {rule_name} to check"
