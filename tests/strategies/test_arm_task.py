"""The 5-D task of the arm: its singularity measure against numpy's SVD of Pinocchio's
Jacobian, the closed form against Pinocchio, the projection onto what the arm reaches."""

from __future__ import annotations

import math

import numpy as np
import pytest

from modelctl.kinematics import schunk
from modelctl.model import forward
from strategies.arm_task import ArmTask


@pytest.fixture(scope="module")
def task(arm):
    return ArmTask(arm, schunk.SchunkDH(), "cutter_tip", length=0.01)


def _samples(arm, n, seed):
    return np.random.default_rng(seed).uniform(arm.lower, arm.upper, size=(n, arm.nv))


@pytest.mark.parametrize("length", [0.01, 0.1, 0.444])
def test_the_measure_is_the_smallest_singular_value_of_the_weighted_task_jacobian(arm, length):
    t = ArmTask(arm, schunk.SchunkDH(), "cutter_tip", length=length)
    for q in _samples(arm, 400, 1):
        A, _ = t.jacobian(q)
        sv = np.linalg.svd(A, compute_uv=False)
        assert t.measure(q) == pytest.approx(sv[-1], abs=1e-12, rel=1e-9)


def test_the_measure_is_accurate_down_to_the_stretched_elbow(arm, task):
    for q3 in (0.0, 1e-9, 1e-6, 1e-3, -1e-4):
        q = np.array([0.3, -0.5, q3, 1.2, 0.4])
        A, _ = task.jacobian(q)
        assert task.measure(q) == pytest.approx(np.linalg.svd(A, compute_uv=False)[-1],
                                                abs=1e-14, rel=1e-6)
    assert task.measure(np.zeros(5)) == pytest.approx(0.0, abs=1e-15)   # the start pose


def test_the_position_measure_is_the_smallest_singular_value_of_the_tip_jacobian(arm, task):
    for q in _samples(arm, 300, 2):
        A, _ = task.jacobian(q)
        assert task.position_measure(q) == pytest.approx(
            np.linalg.svd(A[:3], compute_uv=False)[-1], abs=1e-12, rel=1e-9)


def test_the_task_values_are_pinocchios_cutter_tip_and_the_angles(arm, task):
    ws = arm.workspace()
    fid = arm.frame_id("cutter_tip")
    for q in _samples(arm, 200, 3):
        forward(arm, ws, q)
        x = task.value(q)
        assert np.allclose(x[:3], ws.data.oMf[fid].translation, atol=1e-12)
        assert x[3] == pytest.approx(q[1] + q[2] + q[3]) and x[4] == q[4]


def test_the_closed_form_reaches_the_task_on_the_branch_it_is_asked_for(arm, task):
    lower, upper = np.array(arm.lower), np.array(arm.upper)
    hits = 0
    for q in _samples(arm, 300, 5):
        elbow = "up" if q[2] >= 0 else "down"
        reach = "front" if task.reach(q) >= 0 else "back"
        sol = task.closed_form(task.value(q), elbow, reach, float(q[0]), lower, upper)
        if sol is None:
            continue
        hits += 1
        assert np.allclose(task.value(sol), task.value(q), atol=1e-9)
        assert np.sign(sol[2]) == np.sign(q[2]) or abs(q[2]) < 1e-9
    assert hits > 250          # every sample is reachable; a few lie beyond the limits


def test_within_reach_leaves_a_reachable_task_alone_and_pulls_others_to_the_edge(arm, task):
    lower, upper = np.full(5, -10.0), np.full(5, 10.0)   # the workspace without limits
    rng = np.random.default_rng(6)
    for q in _samples(arm, 200, 7):
        x = task.value(q)
        if abs(q[2]) > 0.6 and task.reach(q) > 0:          # reachable with the bend kept
            assert task.within_reach(x, "front", 0.6) == pytest.approx(x, abs=1e-12)
    for _ in range(300):
        # targets anywhere: out of reach, or with an approach the arm cannot take there
        x = (*rng.uniform([-1.2, -1.2, -0.8], [1.2, 1.2, 1.4]), rng.uniform(-3, 3), 0.0)
        if math.hypot(x[0], x[1]) < 0.05:
            continue
        y = task.within_reach(x, "front", 0.0)
        sol = task.closed_form(y, "up", "front", math.atan2(y[1], y[0]), lower, upper)
        assert sol is not None, (x, y)
        moved = math.dist(x[:3], y[:3])
        full = task.dh.a2 + task.dh.a3 + task.L4
        shoulder = np.array([0.0, 0.0, task.dh.d1])
        # the tip moves only when it was out of the arm's reach, onto that reach
        if np.linalg.norm(np.array(x[:3]) - shoulder) <= full:
            assert moved < 1e-9
        else:
            assert np.linalg.norm(np.array(y[:3]) - shoulder) == pytest.approx(full, rel=1e-9)


def test_nearest_in_limits_keeps_the_tip_and_moves_the_approach_into_the_limits(arm, task):
    lower, upper = np.array(arm.lower) + 0.01, np.array(arm.upper) - 0.01
    # the flat station's red wire: pointing the cutter level there needs q4 beyond -1.96
    x = (0.426, 0.261, 0.046, 0.0, 0.0)
    assert task.closed_form(x, "up", "front", 0.5, lower, upper) is None
    sol = task.nearest_in_limits(x, "up", "front", 0.5, lower, upper)
    assert sol is not None
    assert np.allclose(task.value(sol)[:3], x[:3], atol=1e-9)
    assert np.all(sol >= lower - 1e-12) and np.all(sol <= upper + 1e-12)
    # the approach moved as little as it had to: a limit is (nearly) reached
    assert np.min(np.minimum(sol - lower, upper - sol)[1:4]) < 1e-4
