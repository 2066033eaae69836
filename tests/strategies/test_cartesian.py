"""The Cartesian strategy: continuous on any stylus path (through singular and unreachable
regions), exact where the task is reachable (Pinocchio), the elbow branch kept, the arm
never held at the stretched start pose, the slow-down ramp only toward the singular set,
the dropped yaw, and its settings."""

from __future__ import annotations

import itertools
import math

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from modelctl.errors import ConfigError
from modelctl.kinematics import omni
from modelctl.kinematics.stylus import stylus_direction
from modelctl.model import forward
from modelctl.operator.cartesian_hand import CartesianHand
from strategies.cartesian import CLOSED
from strategies.registry import available, create

DT = 0.01
#: a stylus pose in the middle of the Omni's range, the gimbal at its inkwell angles
GRIP = (0.0, 0.87, 1.09, 0.0, 0.7854, 0.0)
BENT = [0.2, -0.9, 1.0, 1.1, 0.3]


def make(arm, **params):
    return create("cartesian", arm, params, "test.teleop.toml")


def drive(s, arm, make_master, make_slave, q0, path):
    """Engage at ``q0`` with the stylus at path[0], then follow ``path`` (stylus joints per
    cycle), the guard letting every command through. Returns the commands."""
    sl = make_slave(arm, q0)
    s.engage(make_master(path[0]), sl)
    out = []
    for k, joints in enumerate(path):
        q = s.command(make_master(joints, t=k * DT), sl, DT).copy()
        sl.q_sent[:] = q
        out.append(q)
    return np.array(out)


def segment(a, b, n):
    return [tuple(np.array(a) + (np.array(b) - np.array(a)) * k / n) for k in range(1, n + 1)]


def test_it_is_installed_as_a_plugin():
    assert available()["cartesian"] == "strategies.cartesian:create"


stylus = st.tuples(st.floats(-0.96, 0.96), st.floats(0.0, 1.745), st.floats(-0.785, 1.222),
                   st.floats(-2.5, 2.5), st.floats(-1.39, 0.96), st.floats(-2.6, 2.6))


@settings(max_examples=25, deadline=None)
@given(waypoints=st.lists(stylus, min_size=2, max_size=5), start=st.sampled_from(
    [[0.0] * 5, BENT, [-0.5, -0.3, 0.05, 0.9, 0.0], [1.0, -1.2, 1.9, -1.0, 2.0]]),
    steps=st.integers(5, 60))
def test_the_command_never_jumps_more_than_the_rate_limit(arm, make_master, make_slave,
                                                         waypoints, start, steps):
    # stylus paths anywhere in the Omni's range: far out of the arm's reach, through the
    # stretched elbow (the start pose q = 0 is on the singular set), at the joint limits
    s = make(arm)
    path = []
    for a, b in itertools.pairwise(waypoints):
        rel_a = (a[0], a[1], a[1] + a[2], *a[3:])            # θ3 absolute
        rel_b = (b[0], b[1], b[1] + b[2], *b[3:])
        path += segment(rel_a, rel_b, steps)
    qs = drive(s, arm, make_master, make_slave, start, [path[0], *path])
    limit = np.asarray(arm.velocity_limit) * 0.98 * DT + 1e-12
    steps_taken = np.abs(np.diff(np.vstack([start, qs]), axis=0))
    assert np.all(steps_taken <= limit), steps_taken.max(axis=0)
    # the elbow branch of the engage pose is kept (q = 0 counts as elbow up)
    assert np.all(qs[:, 2] >= 0.0) if start[2] >= 0 else np.all(qs[:, 2] <= 0.0)
    lo, hi = np.array(arm.lower) + 0.01, np.array(arm.upper) - 0.01
    assert np.all(qs >= lo - 1e-12) and np.all(qs <= hi + 1e-12)
    assert np.all(np.isfinite(qs))


def stylus_for(s, p_target, grip=GRIP):
    """The stylus joints (θ3 absolute) that put the strategy's tip target at ``p_target``
    (the engage was at ``grip``), the gimbal left at the grip's angles."""
    R = np.array(s.view.R)
    P0 = omni.fk(grip[:3])
    P = P0 + R.T @ (np.asarray(p_target) - np.array(s._p0)) / s.scale
    theta = omni.ik(P)
    return (*theta, *grip[3:])


def test_the_task_is_followed_exactly_where_it_is_reachable(arm, make_master, make_slave):
    s = make(arm, alpha=[1.0] * 5)
    ws = arm.workspace()
    fid = arm.frame_id("cutter_tip")
    rng = np.random.default_rng(8)
    sl = make_slave(arm, BENT)
    s.engage(make_master(GRIP), sl)
    p_start = np.array(s.task.value(np.array(BENT))[:3])
    checked = 0
    for _ in range(12):
        goal = p_start + rng.uniform(-0.05, 0.05, 3)
        joints = stylus_for(s, goal)
        for k in range(300):
            q = s.command(make_master(joints, t=k * DT), sl, DT)
            sl.q_sent[:] = q
        assert s.mode == CLOSED
        assert np.allclose(s.target[:3], goal, atol=1e-12)
        # the arm follows the nearest task it reaches exactly; the target itself where it
        # reaches it (elsewhere the approach gave way: the tip is still exact)
        x = s.reached
        forward(arm, ws, q)
        assert np.allclose(ws.data.oMf[fid].translation, goal, atol=1e-9)
        assert np.allclose(x[:3], goal, atol=1e-9)
        assert q[1] + q[2] + q[3] == pytest.approx(x[3], abs=1e-9)
        assert q[4] == pytest.approx(x[4], abs=1e-12) and x[4] == pytest.approx(s.target[4])
        checked += x[3] == pytest.approx(s.target[3], abs=1e-12)
    assert checked >= 8          # most targets are reached with the stylus's own approach


def test_its_own_smoothing_only_delays_joint_3(arm, make_master, make_slave):
    fast, slow = make(arm, alpha=[1.0] * 5), make(arm)
    goal_joints = (0.1, 0.8, 1.05, 0.0, 0.7854, 0.0)
    path = [GRIP] + [goal_joints] * 600
    a = drive(fast, arm, make_master, make_slave, BENT, path)
    b = drive(slow, arm, make_master, make_slave, BENT, path)
    assert np.abs(a[20, 2] - b[20, 2]) > 1e-3                 # joint 3 lags ...
    assert np.allclose(a[:, [0, 1, 3, 4]], b[:, [0, 1, 3, 4]])
    assert np.allclose(a[-1], b[-1], atol=1e-9)                # ... and arrives


@pytest.mark.parametrize("move", [
    (0.0, 0.0, 0.25),     # the stylus toward the user: the cutter back toward the base
    (0.0, 0.15, 0.0),     # up
    (0.0, -0.15, 0.0),    # down
    (0.25, 0.0, 0.0),     # to the side
    (0.0, 0.0, -0.25),    # further out than the stretched arm reaches: only sideways parts
], ids=["back", "up", "down", "side", "out"])
def test_the_stretched_start_pose_does_not_hold_the_arm(arm, make_master, make_slave, move):
    s = make(arm, alpha=[1.0] * 5)
    P0 = omni.fk(GRIP[:3])
    P = P0 + 0.2 * np.array(move)
    joints = (*omni.ik(P), *GRIP[3:])
    # the closed form's goal may be a radian away in joint space: 2-3 s at the joints' speed
    qs = drive(s, arm, make_master, make_slave, np.zeros(5), [GRIP] + segment(GRIP, joints, 30)
               + [joints] * 700)
    tip = np.array(s.task.value(qs[-1])[:3])
    reach = np.linalg.norm(np.array(s.target[:3]) - [0.0, 0.0, 0.268])
    if reach < 0.804:             # the tip gets to the target, exactly
        assert np.abs(qs[30] - qs[0]).max() > 0.05         # moving from the first cycles on
        assert np.allclose(s.reached[:3], s.target[:3], atol=1e-12)
        assert np.allclose(tip, s.target[:3], atol=1e-6), (tip, s.target)
    else:                         # beyond the stretched arm's reach: near the nearest point
        # it reaches, on the singular set, where the damped steps approach it slowly
        assert np.allclose(tip, s.reached[:3], atol=5e-4), (tip, s.reached)
        assert np.linalg.norm(tip - [0.0, 0.0, 0.268]) == pytest.approx(0.8043, abs=5e-4)


def test_the_ramp_slows_the_approach_to_the_singular_set_only(arm, make_master, make_slave):
    # bend = 0: the approach never gives way, so an outward target drives the elbow
    # toward the stretched pose (q3 = 0) by the closed form
    s = make(arm, alpha=[1.0] * 5, bend=0.0)
    q0 = np.array([0.0, -0.4, 0.4, 0.8, 0.0])
    sl = make_slave(arm, q0)
    s.engage(make_master(GRIP), sl)
    assert 0.0 < s.task.measure(q0) < s.sigma_slow
    p0 = np.array(s.task.value(q0)[:3])
    out = stylus_for(s, p0 + np.array([0.06, 0.0, 0.0]))     # outward: q3 toward 0
    back = stylus_for(s, p0 - np.array([0.10, 0.0, 0.0]))    # inward: away from it
    sigmas, slowed = [s.task.measure(q0)], []
    for k in range(300):
        q = s.command(make_master(out, t=k * DT), sl, DT)
        sl.q_sent[:] = q
        sigmas.append(s.task.measure(q))
        slowed.append(s.slowdown < 1.0)
    sig = np.array(sigmas)
    assert sum(slowed) > 50 and sig[-1] > 0.0                  # slowed, never reached 0
    near = sig[:-1] < s.sigma_slow                             # the ramp's zone
    drop = (sig[:-1] - sig[1:])[near]
    allowed = s.approach_rate * sig[:-1][near] * DT
    assert np.all(drop <= allowed * 1.05 + 1e-9)               # first order: 5 % slack
    for k in range(300):
        q = s.command(make_master(back, t=k * DT), sl, DT)
        sl.q_sent[:] = q
        assert s.slowdown == 1.0                               # moving away: never slowed
    assert s.task.measure(q) > s.sigma_slow


def test_the_yaw_out_of_the_arms_plane_is_dropped_and_reported(arm, make_master, make_slave):
    s = make(arm, alpha=[1.0] * 5)
    sl = make_slave(arm, [0.0, -0.9, 1.0, 1.1, 0.3])
    s.engage(make_master(GRIP), sl)
    theta_d = s.target[3]
    d0 = np.array(stylus_direction(GRIP))
    for yaw in (0.3, -0.6, 1.0):
        c, sn = math.cos(yaw), math.sin(yaw)
        d = np.array([c * d0[0] + sn * d0[2], d0[1], -sn * d0[0] + c * d0[2]])  # about up
        hand = CartesianHand(d, 0.0)
        t4, t5 = hand.gimbal(GRIP[0], GRIP[2])
        joints = (*GRIP[:3], t4, t5, 0.0)
        assert np.allclose(stylus_direction(joints), d, atol=1e-12)
        s.command(make_master(joints), sl, DT)
        # the base is at 0: the stylus's heading turned by yaw about the vertical
        arm_d = s.view.apply(tuple(d))
        assert s.dropped_yaw == pytest.approx(math.asin(arm_d[1]), abs=1e-12)
        assert abs(s.dropped_yaw) == pytest.approx(
            math.asin(abs(math.sin(yaw)) * math.hypot(d0[0], d0[2])), abs=1e-9)
        assert s.target[3] == pytest.approx(theta_d, abs=1e-12)   # the pitch is unchanged


def test_before_engaging_it_holds_and_clutching_does_not_jump(arm, make_master, make_slave):
    s = make(arm)
    sl = make_slave(arm, BENT)
    assert np.array_equal(s.command(make_master(GRIP), sl, DT), BENT)
    far = (0.4, 0.5, 0.9, 0.2, 0.3, 0.5)
    s.engage(make_master(far), sl)
    assert np.allclose(s.command(make_master(far), sl, DT), BENT, atol=1e-12)


@pytest.mark.parametrize("params, match", [
    ({"sigma_slow": 1e-5}, "sigma_slow"),
    ({"alpha": [1, 1, 0, 1, 1]}, "alpha"),
    ({"speed_scale": 1.5}, "speed_scale"),
    ({"view_pitch": 1.6}, "view_pitch"),
    ({"scale": -1.0}, "scale"),
    ({"grain": 1.0}, "grain"),
    ({"max_lead": 0.0}, "max_lead"),
])
def test_a_bad_setting_is_one_line_naming_the_key(arm, params, match):
    with pytest.raises(ConfigError, match=match) as err:
        make(arm, **params)
    assert "\n" not in str(err.value) and "test.teleop.toml" in str(err.value)


def test_an_arm_without_the_closed_form_is_refused(omni_model):
    with pytest.raises(ConfigError, match="5-joint arm"):
        make(omni_model)


def test_while_the_guard_holds_the_arm_the_command_stops_at_max_lead(arm, make_master,
                                                                     make_slave):
    # the guard holds the arm at the engage pose (q_sent never moves): the command runs
    # toward the stylus's target no further than max_lead from it, then resumes smoothly
    s = make(arm, alpha=[1.0] * 5, max_lead=0.1)
    sl = make_slave(arm, BENT)
    s.engage(make_master(GRIP), sl)
    p0 = np.array(s.task.value(np.array(BENT))[:3])
    far = stylus_for(s, p0 + np.array([-0.15, 0.1, 0.05]))
    held = np.array(BENT, dtype=float)
    qs = [s.command(make_master(far, t=k * DT), sl, DT).copy() for k in range(300)]
    qs = np.array(qs)
    assert np.all(np.abs(qs - held) <= 0.1 + 1e-12)
    assert np.max(np.abs(qs[-1] - held)) == pytest.approx(0.1, abs=1e-9)   # it got there
    limit = np.asarray(arm.velocity_limit) * 0.98 * DT + 1e-12
    assert np.all(np.abs(np.diff(qs, axis=0)) <= limit)
    # the guard lets the arm go: the command goes on from where it stood, no jump back
    for k in range(400):
        q = s.command(make_master(far, t=(300 + k) * DT), sl, DT)
        assert np.all(np.abs(q - qs[-1]) <= limit * (k + 1))
        sl.q_sent[:] = q
    assert np.allclose(s.task.value(q)[:3], s.reached[:3], atol=1e-6)
