"""The QP layer never freezes the arm where it could move (issue 10, parts 1 and 2).

From accepted configurations next to each rule's boundary: dq = 0 satisfies the QP's
rows and box (so the QP is feasible), any command is sent or projected unless the solver
itself fails, and a command that backs away from the boundary is never held. Random
jumps across the workspace are projected, not held. Every sent configuration is judged
by the independent checker (tests/modelctl/safety/independent.py).
"""

from __future__ import annotations

import numpy as np
import pytest
from hypothesis import HealthCheck, assume, given, settings
from hypothesis import strategies as st

from modelctl.safety import kernels
from modelctl.safety.verdict import Status

DT = 0.01
BOUNDARY_RULES = ("joint_limits", "table", "self_collision")
#: accepted configurations to start the search for a boundary from (perturbed)
STARTS = ((0.2, -0.6, 0.6, 0.3, 0.1), (0.0, -0.9, 1.2, 0.3, 0.0), (-2.0, 0.2, -0.9, -0.4, 1.0),
          (1.5, -0.8, 0.5, 0.2, -1.5))
FILTERED = settings(max_examples=40, suppress_health_check=[HealthCheck.filter_too_much])


@pytest.fixture(scope="module")
def qp(arm, arm_config):
    from modelctl.safety.guard import SafetyGuard

    return SafetyGuard.from_config(arm, arm_config, qp=True)


def _margin(guard, q: np.ndarray, rule: str) -> float:
    guard.check(q, q, DT)
    return guard.verdict.margin(rule)


def _near_boundary(guard, arm, data, rule: str) -> np.ndarray:
    """An accepted configuration whose ``rule`` margin is in [0, eps], eps <= 1e-3."""
    base = np.array(data.draw(st.sampled_from(STARTS), label="base"))
    q0 = base + np.array(data.draw(st.tuples(*[st.floats(-0.6, 0.6)] * arm.nv), label="off"))
    assume(guard.check(q0, q0, DT).ok)
    eps = data.draw(st.sampled_from([0.0, 1e-7, 2.3e-5, 3e-4, 1e-3]), label="eps")
    if rule == "joint_limits":
        k = data.draw(st.integers(0, arm.nv - 1), label="joint")
        q = q0.copy()
        q[k] = guard.rules[0].lower[k] + eps if data.draw(st.booleans(), label="lower") else \
            guard.rules[0].upper[k] - eps
        assume(guard.check(q, q, DT).ok)
        return q
    # Newton steps down the rule's margin until it is violated, then bisect the last step
    # to a margin just above eps
    q_in, q_out = q0, None
    for _ in range(30):
        m = _margin(guard, q_in, rule)
        g = _gradient(guard, q_in, rule)
        if not np.linalg.norm(g) > 1e-9:
            break
        q_next = q_in - (1.5 * m + 1e-3) * g / (g @ g)
        if np.any(q_next < arm.lower) or np.any(q_next > arm.upper):
            break
        if _margin(guard, q_next, rule) < eps:
            q_out = q_next
            break
        q_in = q_next
    assume(q_out is not None)
    for _ in range(50):
        mid = 0.5 * (q_in + q_out)
        if _margin(guard, mid, rule) >= eps:
            q_in = mid
        else:
            q_out = mid
    q = q_in
    assume(guard.check(q, q, DT).ok)
    assert _margin(guard, q, rule) < eps + 1e-4
    return q


def _gradient(guard, q: np.ndarray, rule: str) -> np.ndarray:
    """Central differences of the rule's margin (the guard's exact check only)."""
    h = 1e-6
    g = np.zeros(len(q))
    for k in range(len(q)):
        e = np.zeros(len(q))
        e[k] = h
        g[k] = (_margin(guard, q + e, rule) - _margin(guard, q - e, rule)) / (2 * h)
    return g


def _assert_safe(out, q_prev, arm, arm_config, spheres, independent):
    s = arm_config.safety
    problems = independent.violations(out, q_prev, DT, arm, spheres, s.table.z_min,
                                      s.limits.margin, spheres.buffer)
    assert problems == [], problems


@pytest.mark.parametrize("rule", BOUNDARY_RULES)
@FILTERED
@given(data=st.data())
def test_rest_is_always_feasible(qp, arm, rule, data):
    """From an accepted q_prev, dq = 0 satisfies every row and the box of the QP."""
    q = _near_boundary(qp, arm, data, rule)
    prev = qp._prev_state(q, DT)
    assert qp._prev_safe
    proj = qp.projection
    cmd = q + np.array(data.draw(st.tuples(*[st.floats(-0.5, 0.5)] * arm.nv)))
    assert proj.prepare(prev, cmd)
    proj.linearize(prev, True)
    assert np.all(proj.lb <= 0.0) and np.all(proj.ub >= 0.0)
    assert np.all(proj.h >= 0.0)
    assert kernels.violation(np.zeros(arm.nv), proj.G, proj.h, proj.lb, proj.ub) == 0.0
    _out, v = qp.filter(q, cmd, DT)
    assert v.status is not Status.HELD_INFEASIBLE or "QP solver failed" in v.detail


@pytest.mark.parametrize("rule", BOUNDARY_RULES)
@FILTERED
@given(data=st.data())
def test_backing_out_is_never_held(qp, arm, arm_config, spheres, independent, rule, data):
    """A command that moves away from the boundary is accepted or projected, at any speed
    up to 3x the velocity limit, and what is sent is safe."""
    q = _near_boundary(qp, arm, data, rule)
    g = _gradient(qp, q, rule)
    assume(np.linalg.norm(g) > 1e-6)
    speed = data.draw(st.floats(0.05, 3.0), label="speed (x velocity limit)")
    step = g / np.abs(g).max() * speed * arm.velocity_limit.min() * DT
    cmd = q + step
    out, v = qp.filter(q, cmd, DT)
    assert v.status in (Status.ACCEPTED, Status.PROJECTED), v.message
    _assert_safe(out, q, arm, arm_config, spheres, independent)


def test_random_jumps_are_projected_not_held(qp, arm, arm_config, spheres, independent):
    """300 commands anywhere in (and beyond) the joint box from accepted configurations."""
    rng = np.random.default_rng(7)
    statuses: dict[str, int] = {}
    done = 0
    while done < 300:
        q = rng.uniform(arm.lower + 0.02, arm.upper - 0.02)
        if not qp.check(q, q, DT).ok:
            continue
        cmd = rng.uniform(arm.lower - 0.5, arm.upper + 0.5)
        out, v = qp.filter(q, cmd, DT)
        statuses[v.status.value] = statuses.get(v.status.value, 0) + 1
        assert v.ok, v.message
        _assert_safe(out, q, arm, arm_config, spheres, independent)
        done += 1
    assert statuses.get("projected", 0) == 300


def test_adversarial_stream_holds_only_for_solver_failures(qp, arm, arm_config, spheres,
                                                           independent):
    """The outside test of the issue, shortened: random targets in and beyond the joint
    box, approached at 0.2-3x the velocity limit, sudden jumps, NaN and wrongly sized
    commands. ``held_infeasible`` may only come from a solver failure, reported as such;
    bad input is held as bad input; every sent configuration is safe."""
    rng = np.random.default_rng(11)
    q = np.array([0.2, -0.6, 0.6, 0.3, 0.1])
    assert qp.check(q, q, DT).ok
    target = q.copy()
    statuses: dict[str, int] = {}
    for cycle in range(3000):
        if cycle % 150 == 0:
            target = rng.uniform(arm.lower - 0.3, arm.upper + 0.3)
            speed = rng.uniform(0.2, 3.0)
        kind = rng.random()
        if kind < 0.02:
            cmd: object = rng.uniform(arm.lower - 1, arm.upper + 1)        # a jump
        elif kind < 0.03:
            cmd = np.where(rng.random(arm.nv) < 0.5, np.nan, q)
        elif kind < 0.04:
            cmd = np.zeros(int(rng.integers(0, 9)) if rng.random() < 0.9 else 6)
        else:
            step = np.clip(target - q, -1, 1) * speed * arm.velocity_limit * DT
            cmd = q + step
        out, v = qp.filter(q, cmd, DT)
        statuses[v.status.value] = statuses.get(v.status.value, 0) + 1
        if v.status is Status.HELD_INFEASIBLE:
            assert "QP solver failed" in v.detail, v.message
        if v.ok:
            _assert_safe(out, q, arm, arm_config, spheres, independent)
        else:
            np.testing.assert_array_equal(out, q)
        q = out.copy()
    held = statuses.get("held_infeasible", 0) + statuses.get("held_unsafe_solution", 0)
    assert held <= 3, statuses                       # 6.6 % before this fix
    assert statuses.get("projected", 0) > 300, statuses
