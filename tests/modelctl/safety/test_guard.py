"""The SafetyGuard: one verdict per command, the safe configuration to send."""

from __future__ import annotations

import numpy as np
import pytest

from modelctl.errors import ConfigError, InputError
from modelctl.kinematics import schunk
from modelctl.safety.guard import SafetyGuard
from modelctl.safety.verdict import Status

DT = 0.01
SAFE = np.array([0.2, -0.6, 0.6, 0.3, 0.1])
NEAR_TABLE = schunk.ik([0.40, 0.0, 0.10], 1.2)      # cutter tip about 2 cm above z_min
# link2 close to the J1 module. It was [0.127, 0.40, -0.718, ...] before the tighter spheres
# of issue 10, part 4 (J1 flat-top cover, eq. 8.1 stacks on the housings): link 2 now comes
# 0.16 rad closer, and with q3 = -0.718 the cutter would reach the table first
NEAR_BASE = np.array([0.127, 0.56, -1.0, 0.585, -0.644])


def test_safe_small_step_is_accepted(guard):
    cmd = SAFE + 0.001
    out, v = guard.filter(SAFE, cmd, DT)
    assert v.status is Status.ACCEPTED and v.ok
    np.testing.assert_array_equal(out, cmd)
    assert all(m >= 0 for m in v.as_dict()["margins"].values())


def test_joint_limit(guard, arm):
    q = np.array([0.0, -0.5, 0.6, arm.upper[3] - 0.012, 0.0])   # 2 mrad inside the soft limit
    cmd = q.copy()
    cmd[3] += 0.005
    out, v = guard.filter(q, cmd, 0.05)
    assert v.status is Status.REJECTED_LIMIT and v.rule == "joint_limits"
    assert "joint4" in v.detail
    np.testing.assert_array_equal(out, q)


def test_velocity(guard):
    out, v = guard.filter(SAFE, SAFE + np.array([0, 0, 0.01, 0, 0]), DT)  # 1 rad/s > 0.44
    assert v.status is Status.REJECTED_VELOCITY and "joint3" in v.detail
    np.testing.assert_array_equal(out, SAFE)


def test_table(guard):
    guard.check(NEAR_TABLE, NEAR_TABLE, DT)
    assert guard.verdict.ok and 0.0 < guard.verdict.margin("table") < 0.03
    cmd = NEAR_TABLE + np.array([0, 0.06, 0, 0, 0])             # shoulder down: ~3 cm lower
    out, v = guard.filter(NEAR_TABLE, cmd, 1.0)
    assert v.status is Status.REJECTED_TABLE and v.rule == "table"
    assert v.margin("table") < 0
    np.testing.assert_array_equal(out, NEAR_TABLE)


def test_self_collision_names_the_pair(guard):
    guard.check(NEAR_BASE, NEAR_BASE, DT)
    assert guard.verdict.ok
    cmd = NEAR_BASE + np.array([0, 0.02, 0, 0, 0])
    out, v = guard.filter(NEAR_BASE, cmd, 1.0)
    assert v.status is Status.REJECTED_SELF_COLLISION
    assert v.pair == "base_link-link2"
    assert "base_link/j1_module" in v.detail and "link2/" in v.detail
    np.testing.assert_array_equal(out, NEAR_BASE)


@pytest.mark.parametrize("cmd", [
    [np.nan, 0, 0, 0, 0], [0, np.inf, 0, 0, 0], [0, 0, -np.inf, 0, 0],
    [0.1] * 4, [0.1] * 6, [[0.1] * 5], "five", None, [1e308, 0, 0, 0, 1e308 * 10],
])
def test_bad_commands_are_held(guard, cmd):
    out, v = guard.filter(SAFE, cmd, DT)
    assert v.status is Status.HELD_BAD_INPUT and not v.ok
    np.testing.assert_array_equal(out, SAFE)


@pytest.mark.parametrize("dt", [0.0, -0.01, np.nan, np.inf, "0.01", None])
def test_bad_cycle_time_is_held(guard, dt):
    out, v = guard.filter(SAFE, SAFE, dt)
    assert v.status is Status.HELD_BAD_INPUT and "dt" in v.detail
    np.testing.assert_array_equal(out, SAFE)


def test_bad_previous_configuration_raises(guard):
    with pytest.raises(InputError):
        guard.filter([np.nan] * 5, SAFE, DT)
    with pytest.raises(InputError):
        guard.filter([0.0] * 4, SAFE, DT)


def test_huge_finite_commands_are_rejected_not_sent(guard):
    out, v = guard.filter(SAFE, SAFE + 1e200, DT)
    assert not v.ok
    np.testing.assert_array_equal(out, SAFE)


# -- the QP layer ---------------------------------------------------------------------------
def test_projection_slides_along_the_table(qp_guard, guard, arm_config):
    """Pushing the tool down and forward into the table: without the QP the arm stops
    dead; with it the cutter slides forward, staying above the table."""
    z_min = arm_config.safety.table.z_min
    results = {}
    for name, g in (("hold", guard), ("qp", qp_guard)):
        q = NEAR_TABLE.copy()
        statuses = set()
        for _ in range(200):
            target = schunk.position(q) + np.array([0.0015, 0.0, -0.0015])
            try:
                cmd = schunk.ik(target, q[1] + q[2] + q[3])
            except Exception:
                break
            cmd = q + np.clip(cmd - q, -0.004, 0.004)     # within the velocity limit
            out, v = g.filter(q, cmd, DT)
            statuses.add(v.status)
            assert v.ok or np.array_equal(out, q)
            q = out.copy()
            assert schunk.cutter_tip(q)[2] >= z_min
        results[name] = (schunk.cutter_tip(q), statuses)
    start = schunk.cutter_tip(NEAR_TABLE)
    hold_tip, hold_statuses = results["hold"]
    qp_tip, qp_statuses = results["qp"]
    assert Status.REJECTED_TABLE in hold_statuses
    assert Status.PROJECTED in qp_statuses
    assert qp_tip[0] - start[0] > 0.03                 # slid at least 3 cm forward
    assert qp_tip[0] - hold_tip[0] > 0.02              # where the holding guard stopped
    assert qp_tip[2] - z_min < 0.03                    # and stayed down on the table


@pytest.mark.parametrize("solver", ["active_set", "osqp", "daqp", "proxqp"])
def test_solvers_agree(arm, arm_config, solver):
    g = SafetyGuard.from_config(arm, arm_config, qp=True, solver=solver)
    ref = SafetyGuard.from_config(arm, arm_config, qp=True, solver="osqp")
    cmd = NEAR_TABLE + np.array([0.0, 0.06, 0.0, 0.0, 0.0])
    out, v = g.filter(NEAR_TABLE, cmd, 1.0)
    out_ref, v_ref = ref.filter(NEAR_TABLE, cmd, 1.0)
    assert v.status is Status.PROJECTED and v_ref.status is Status.PROJECTED
    np.testing.assert_allclose(out, out_ref, atol=1e-5)
    assert v.margin("table") >= 0


def test_unknown_solver(arm, arm_config):
    with pytest.raises(ConfigError, match="not installed"):
        SafetyGuard.from_config(arm, arm_config, qp=True, solver="gurobi-9000")


def test_starting_outside_a_limit_holds_and_says_why(qp_guard, arm):
    q = SAFE.copy()
    q[2] = arm.upper[2] + 0.05                         # 5 cm outside: no step fixes it in dt
    out, v = qp_guard.filter(q, q, DT)
    assert v.status is Status.HELD_INFEASIBLE
    assert "joint3" in v.detail and "outside a limit" in v.detail
    np.testing.assert_array_equal(out, q)


def _just_above_the_table(guard) -> np.ndarray:
    """NEAR_TABLE lowered by the shoulder until the table margin is below 1e-5 m."""
    lo, hi = 0.0, 0.2                                   # shoulder down by hi: in the table
    for _ in range(40):
        mid = 0.5 * (lo + hi)
        q = NEAR_TABLE + np.array([0.0, mid, 0.0, 0.0, 0.0])
        if guard.check(q, q, DT).ok:
            lo = mid
        else:
            hi = mid
    q = NEAR_TABLE + np.array([0.0, lo, 0.0, 0.0, 0.0])
    assert guard.check(q, q, DT).ok and guard.verdict.margin("table") < 1e-5
    return q


def test_an_unsafe_solver_answer_is_caught(qp_guard, monkeypatch):
    """The solver is never trusted: an answer that breaks a rule, even halved a few
    times, is replaced by a hold."""
    start = _just_above_the_table(qp_guard)
    into_the_table = np.array([0.0, 0.4, 0.0, 0.0, 0.0])
    monkeypatch.setattr(qp_guard.projection.solver, "solve", lambda *a: into_the_table)
    cmd = start + np.array([0.0, 0.06, 0.0, 0.0, 0.0])
    out, v = qp_guard.filter(start, cmd, 1.0)
    assert v.status is Status.HELD_UNSAFE_SOLUTION and v.rule == "table"
    np.testing.assert_array_equal(out, start)


def test_a_too_long_solver_step_is_shortened_and_checked(qp_guard, monkeypatch):
    """An answer that overshoots is halved until the exact check accepts it."""
    into_the_table = np.array([0.0, 0.05, 0.0, 0.0, 0.0])   # ~3 cm down, 2 cm of room
    monkeypatch.setattr(qp_guard.projection.solver, "solve", lambda *a: into_the_table)
    cmd = NEAR_TABLE + np.array([0.0, 0.06, 0.0, 0.0, 0.0])
    out, v = qp_guard.filter(NEAR_TABLE, cmd, 1.0)
    assert v.status is Status.PROJECTED and v.margin("table") >= 0
    ratio = (out - NEAR_TABLE)[1] / into_the_table[1]
    assert min(abs(ratio - 0.5 ** k) for k in range(1, 6)) < 1e-12     # halved 1-5 times
    np.testing.assert_allclose(out - NEAR_TABLE, ratio * into_the_table, atol=1e-15)
    assert qp_guard.check(NEAR_TABLE, out, 1.0).ok


def test_a_failing_solver_holds(qp_guard, monkeypatch):
    solver = qp_guard.projection.solver

    def fail(*args):
        solver.failure = "OSQP: maximum iterations reached"
        return None

    monkeypatch.setattr(solver, "solve", fail)
    cmd = NEAR_TABLE + np.array([0.0, 0.06, 0.0, 0.0, 0.0])
    out, v = qp_guard.filter(NEAR_TABLE, cmd, 1.0)
    assert v.status is Status.HELD_INFEASIBLE and "maximum iterations" in v.detail
    assert "QP solver failed" in v.detail
    np.testing.assert_array_equal(out, NEAR_TABLE)


def test_weights_must_match_the_joints(arm, arm_config):
    import dataclasses

    safety = dataclasses.replace(arm_config.safety, guard=dataclasses.replace(
        arm_config.safety.guard, qp=True, weights=(1.0, 2.0)))
    with pytest.raises(ConfigError, match="weights has 2 values"):
        SafetyGuard.from_config(arm, dataclasses.replace(arm_config, safety=safety))


def test_check_judges_without_projecting(qp_guard):
    below = NEAR_TABLE + np.array([0.0, 0.06, 0.0, 0.0, 0.0])
    v = qp_guard.check(NEAR_TABLE, below, 1.0)
    assert v.status is Status.REJECTED_TABLE            # filter() would project it
    _, v = qp_guard.filter(NEAR_TABLE, below, 1.0)
    assert v.status is Status.PROJECTED
