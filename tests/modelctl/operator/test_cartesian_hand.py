"""The operator's Cartesian hand: the probe test that tells a Cartesian strategy from a
joint map, the gimbal that holds the stylus's attitude, the hand's inverse kinematics, and
the operator closing the loop through a plant that follows the stylus point."""

from __future__ import annotations

import math

import numpy as np
import pytest

from hardware.masters.sim_omni import SimOmni
from modelctl.clock import SimClock
from modelctl.kinematics import omni
from modelctl.kinematics.stylus import ViewFrame, stylus_direction
from modelctl.operator.cartesian_hand import TURN_RATE, CartesianHand, fit_cartesian, point
from modelctl.operator.scripted import ScriptedOperator
from modelctl.resources import ARM_URDF, shipped_urdf
from modelctl.scene.scene import Scene, scene_path_for
from modelctl.scene.task import TaskState
from modelctl.seams import CUT, DEADMAN

PERIOD = 0.01
#: the default view: stylus point (device frame) → cutter, scaled by 3
CARTESIAN = 3.0 * np.array(ViewFrame().R)
#: the joint-space law of test_scripted.py: stylus (θ1, θ2, θ3 − θ2) → cutter, m/rad
JOINTS = np.array([[0.05, -0.50, 0.05], [0.60, 0.0, 0.0], [0.0, 0.10, 0.50]])


@pytest.fixture(scope="module")
def scene() -> Scene:
    return Scene.load(scene_path_for(shipped_urdf(ARM_URDF)), 0.0)


def steps(rng, n=6):
    return rng.normal(0.0, 0.03, (3, n))


def test_a_turned_scaled_copy_is_recognised_even_with_one_direction_blocked():
    rng = np.random.default_rng(1)
    X = steps(rng)
    A = fit_cartesian(X, CARTESIAN @ X)
    assert A is not None and np.allclose(A, CARTESIAN)
    # at the stretched start pose the cutter cannot go further out (+x): those steps stall
    Y = CARTESIAN @ X
    Y[0] = np.minimum(Y[0], 0.0)
    assert fit_cartesian(X, Y) is not None


def test_a_mirror_a_joint_map_and_too_few_probes_are_not():
    rng = np.random.default_rng(2)
    X = steps(rng)
    mirror = CARTESIAN @ np.diag([1.0, 1.0, -1.0])        # front and back swapped (PPC)
    assert fit_cartesian(X, mirror @ X) is None
    stretched = CARTESIAN @ np.diag([1.0, 2.0, 1.0])     # 2x more along one direction
    assert fit_cartesian(X, stretched @ X) is None
    assert fit_cartesian(X[:, :2], (CARTESIAN @ X)[:, :2]) is None
    noisy = CARTESIAN @ X + rng.normal(0.0, 0.2, X.shape)
    assert fit_cartesian(X, noisy) is None


def test_the_gimbal_holds_the_stylus_pointing_where_it_was_told():
    rng = np.random.default_rng(3)
    for _ in range(300):
        d = rng.normal(size=3)
        d /= np.linalg.norm(d)
        hand = CartesianHand(d, 0.0)
        t1, t2 = rng.uniform(-0.9, 0.9), rng.uniform(0.1, 1.6)
        t3 = t2 + rng.uniform(-0.7, 1.1)
        t4, t5 = hand.gimbal(t1, t3)
        assert np.allclose(stylus_direction((t1, t2, t3, t4, t5, 0.0)), d, atol=1e-12)


def test_the_hand_moves_the_stylus_point_at_the_velocity_asked_for():
    hand = CartesianHand((0.0, -0.3, -0.95), 0.0)
    s = (0.2, 0.9, 0.3)
    u = np.array([0.02, -0.01, 0.03])
    w = hand.joint_velocity(s, u)
    h = 1e-6
    moved = (point([s[k] + h * w[k] for k in range(3)]) - point(s)) / h
    # the damping (0.01 m/rad against singular values of 0.05-0.27 m/rad) costs a percent
    assert np.allclose(moved, u, rtol=0.02, atol=1e-6)
    assert np.allclose(point(s), omni.fk((s[0], s[1], s[1] + s[2])))


def test_aiming_tilts_the_stylus_from_its_level_at_a_bounded_rate():
    level = np.array(stylus_direction((0.0, 0.87, 1.09, 0.0, 0.7854, 0.0)))
    hand = CartesianHand(level, 0.0, level)
    e0 = math.asin(-level[1])
    hand.aim(0.785)
    assert math.asin(-hand.goal[1]) == pytest.approx(e0 + 0.785)
    angles = []
    for _ in range(200):
        before = hand.direction.copy()
        hand.turn(PERIOD)
        angles.append(math.acos(min(1.0, float(before @ hand.direction))))
    assert max(angles) <= TURN_RATE * PERIOD + 1e-12
    assert np.allclose(hand.direction, hand.goal)
    hand.aim(math.pi / 2)                    # the flat station: as far down as a hand goes
    assert math.asin(-hand.goal[1]) <= 1.4 + 1e-12


def run(scene, law, seed=0, seconds=240.0):
    """The operator through a plant: the cutter follows the stylus point (``cartesian``)
    or the stylus joints (``joints``, test_scripted.py's law), 0.08 s behind."""
    clock = SimClock()
    task = TaskState(scene)
    op = ScriptedOperator(SimOmni(clock), clock, task, seed=seed)
    tip = np.array([0.45, 0.0, 0.30])
    cmd = tip.copy()
    engaged_at = None
    cut_was = False
    for k in range(1, int(seconds / PERIOD) + 1):
        if op.done:
            break
        t = k * PERIOD
        clock.sleep_until(t)
        ms = op.read()
        j = ms.joints
        s = np.array([j[0], j[1], j[2] - j[1]]) if law == "joints" else omni.fk(j[:3])
        if ms.buttons & DEADMAN:
            if engaged_at is None:
                engaged_at = (s.copy(), cmd.copy())
            s0, c0 = engaged_at
            cmd = c0 + (JOINTS if law == "joints" else CARTESIAN) @ (s - s0)
        else:
            engaged_at = None
        tip = tip + (cmd - tip) * (PERIOD / 0.08)
        cut = bool(ms.buttons & CUT)
        if cut and not cut_was and ms.buttons & DEADMAN:
            task.cut(t, tip)
        cut_was = cut
        op.observe(t, tip)
    return op, task


def test_it_aims_in_cartesian_terms_when_the_cutter_follows_the_stylus_point(scene):
    op, task = run(scene, "cartesian")
    assert op.cartesian is not None
    assert op.done and (task.wires_cut, task.wrong_wires_cut, task.stations_lost) == (3, 0, 0)


def test_it_keeps_thinking_in_joints_under_a_joint_map(scene):
    op, _ = run(scene, "joints", seconds=30.0)     # past the probes
    assert op.cartesian is None and op.phase not in ("start", "probe")
