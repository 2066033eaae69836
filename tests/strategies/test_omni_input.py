"""Eq. 6.3 against an independent derivation of what it means, on the URDF models.

The meaning claimed (strategies/omni_input.py): u2 is the elevation of the Omni's upper arm,
u4 the elevation of its lower arm relative to the upper arm's extension, and with
K = diag(k1, -1, 0, -1, k5) the arm's upper arm (joint 2 → joint 4, joint 3 at 0) and
forearm (joint 4 → cutter tip) take those elevations. Checked here with link vectors read
off the Pinocchio models of urdf/phantom_omni.urdf and urdf/schunk_5dof.urdf, not with the
formula's own algebra.
"""

from __future__ import annotations

import math

import numpy as np
import pytest

from modelctl.kinematics import omni
from modelctl.model import forward, frame_jacobian, frame_position
from strategies.omni_input import omni_u
from strategies.ppc import DEFAULT_GAINS

K = np.array(DEFAULT_GAINS)


def test_u_by_hand():
    u = omni_u(np.array([0.3, 0.5, 0.2, 0.7, 0.1, -0.4]), np.empty(5))
    assert u.tolist() == pytest.approx([0.3, 0.5, 0.0, 0.2 - 0.5 - math.pi / 2, 0.7])


def _omni_thetas(rng, n):
    """Raw Omni angles inside device-facts §6.4 (θ3 absolute = θ2 + relative elbow)."""
    t1 = rng.uniform(-0.96, 0.96, n)
    t2 = rng.uniform(0.0, 1.745, n)
    rel = rng.uniform(-0.785, 1.222, n)
    return np.column_stack([t1, t2, t2 + rel, rng.uniform(-2.5, 2.5, n), np.zeros(n),
                            np.zeros(n)])


def _elevation(v, horizontal):
    return math.atan2(v[-1] if len(v) == 2 else v, horizontal)


def _omni_links(omni_model, ws, theta):
    """Upper- and lower-arm elevation of the Omni, from its URDF (y is up)."""
    q = np.zeros(omni_model.nv)
    q[:3] = omni.to_model_q(theta[:3])
    forward(omni_model, ws, q)
    sh = frame_position(omni_model, ws, omni_model.frame_id("shoulder"))
    el = frame_position(omni_model, ws, omni_model.frame_id("elbow"))
    tip = frame_position(omni_model, ws, omni_model.frame_id("stylus"))
    out = np.array([-math.sin(theta[0]), 0.0, math.cos(theta[0])])   # the armature's plane
    up, lo = el - sh, tip - el
    return (math.atan2(up[1], up @ out), math.atan2(lo[1], lo @ out))


def _arm_links(arm, ws, q):
    """Upper-arm (J2→J4) and forearm (J4→cutter tip) elevation of the arm (z is up)."""
    forward(arm, ws, q)
    j2 = frame_position(arm, ws, arm.frame_id("joint2"))
    j3 = frame_position(arm, ws, arm.frame_id("joint3"))
    j4 = frame_position(arm, ws, arm.frame_id("joint4"))
    tip = frame_position(arm, ws, arm.frame_id("cutter_tip"))
    out = np.array([math.cos(q[0]), math.sin(q[0]), 0.0])
    up, fo = j4 - j2, tip - j4
    # with q3 = 0, joint 3 lies on the straight line joint 2 - joint 4
    assert np.linalg.norm(np.cross(j3 - j2, up)) < 1e-12
    return (math.atan2(up[2], up @ out), math.atan2(fo[2], fo @ out))


def _wrap(a):
    return (a + math.pi) % (2 * math.pi) - math.pi


def test_u2_and_u4_are_the_omni_link_elevations(omni_model):
    ws = omni_model.workspace()
    u = np.empty(5)
    for theta in _omni_thetas(np.random.default_rng(63), 300):
        e_up, e_lo = _omni_links(omni_model, ws, theta)
        omni_u(theta, u)
        assert u[1] == pytest.approx(e_up, abs=1e-12)
        assert u[3] == pytest.approx(_wrap(e_lo - e_up), abs=1e-12)


def test_the_gains_make_the_arm_copy_the_omni_posture(arm, omni_model):
    ows, aws = omni_model.workspace(), arm.workspace()
    u = np.empty(5)
    for theta in _omni_thetas(np.random.default_rng(64), 300):
        omni_u(theta, u)
        q = K * u                       # eq. 6.2 (absolute; joint limits ignored here)
        assert q[2] == 0.0
        o_up, o_lo = _omni_links(omni_model, ows, theta)
        a_up, a_lo = _arm_links(arm, aws, q)
        assert a_up == pytest.approx(o_up, abs=1e-12)
        assert _wrap(a_lo - o_lo) == pytest.approx(0.0, abs=1e-12)


def test_stylus_down_moves_the_cutter_down(arm):
    """Vertical stylus motions (the horizontal reach of eq. 3.1 kept) at poses all over the
    Omni's range move the cutter tip the same way up or down."""
    ws, tip = arm.workspace(), arm.frame_id("cutter_tip")
    u0, u1 = np.empty(5), np.empty(5)
    for theta in _omni_thetas(np.random.default_rng(65), 500):
        t2, t3 = theta[1], theta[2]
        d = np.array([math.cos(t3), math.sin(t2)])        # d(L1 c2 + L2 s3) = 0
        moved = theta.copy()
        moved[1:3] += 1e-6 * d
        dy = omni.fk(moved[:3])[1] - omni.fk(theta[:3])[1]
        forward(arm, ws, K * omni_u(theta, u0))
        z0 = frame_position(arm, ws, tip)[2]
        forward(arm, ws, K * omni_u(moved, u1))
        z1 = frame_position(arm, ws, tip)[2]
        assert abs(dy) > 1e-9 and np.sign(z1 - z0) == np.sign(dy)


def test_stylus_left_moves_the_cutter_left(arm):
    """θm1 > 0 moves the Omni's tip to -x of the device (the operator's left); the cutter
    moves to +y, the left of an operator behind the arm facing +x."""
    ws, tip = arm.workspace(), arm.frame_id("cutter_tip")
    theta = np.array([0.0, 0.6, 0.5, 0.0, 0.0, 0.0])
    left = theta.copy()
    left[0] += 0.01
    assert omni.fk(left[:3])[0] < omni.fk(theta[:3])[0]
    u = np.empty(5)
    forward(arm, ws, K * omni_u(theta, u))
    y0 = frame_position(arm, ws, tip)[1]
    forward(arm, ws, K * omni_u(left, u))
    assert frame_position(arm, ws, tip)[1] > y0


def test_yaw_turns_the_cutter_the_same_way_seen_from_above(arm):
    """Positive yaw turns the stylus to the operator's right (device-facts §4.3), i.e.
    counter-clockwise seen from above (the lower arm near vertical). With k5 = -1 positive
    yaw turns the cutter counter-clockwise seen from above too, at the station poses."""
    ws, tip = arm.workspace(), arm.frame_id("cutter_tip")
    for q2, q4 in ((-0.57, 1.9), (-0.32, 1.27), (-0.98, 1.9), (-0.61, 1.42)):
        J = frame_jacobian(arm, ws, np.array([0.3, q2, 0.0, q4, 0.0]), tip)
        assert K[4] * J[5, 4] > 0.5           # world z component of the cutter's rotation


def _station_joint_ranges(arm):
    """q2, q4 (q3 = 0, elbow up) that put the cutter tip 0.35-0.6 m out, 2-15 cm high."""
    ws, tip = arm.workspace(), arm.frame_id("cutter_tip")
    forward(arm, ws, np.zeros(5))
    d1 = frame_position(arm, ws, arm.frame_id("joint2"))[2]
    j4 = frame_position(arm, ws, arm.frame_id("joint4"))[0]
    l1 = j4 - frame_position(arm, ws, arm.frame_id("joint2"))[0]
    l2 = frame_position(arm, ws, tip)[0] - j4
    out = []
    for r in np.linspace(0.35, 0.6, 11):
        for h in np.linspace(0.02, 0.15, 8):
            x, z = r, h - d1
            e4 = -math.acos((x * x + z * z - l1 * l1 - l2 * l2) / (2 * l1 * l2))
            e2 = math.atan2(z, x) - math.atan2(l2 * math.sin(e4), l1 + l2 * math.cos(e4))
            q = np.array([0.0, -e2, 0.0, -e4, 0.0])
            forward(arm, ws, q)
            assert frame_position(arm, ws, tip)[[0, 2]] == pytest.approx([r, h], abs=1e-9)
            out.append((r, h, *q))
    return np.array(out)


def test_the_omni_range_covers_the_stations(arm):
    """The numbers of docs/strategies.md: the joint spans the stations need and the part of
    the Omni's ranges the default gains use for them."""
    table = _station_joint_ranges(arm)
    q = table[:, 2:]
    assert q[:, 1].min() == pytest.approx(-0.985, abs=0.005)
    assert q[:, 1].max() == pytest.approx(-0.321, abs=0.005)
    assert q[:, 3].min() == pytest.approx(1.271, abs=0.005)
    assert q[:, 3].max() == pytest.approx(2.209, abs=0.005)
    inside = q[:, 3] <= arm.upper[3] - 0.01
    # with q3 = 0 only the near part is out of joint 4's range: all of R >= 0.45 m is in
    # (closer needs joint 3 bent at engage, which PPC then holds)
    assert inside[table[:, 0] >= 0.45 - 1e-9].all()
    assert not inside[(table[:, 0] <= 0.375) & (table[:, 1] >= 0.02)].any()
    reachable = q[inside]
    # eq. 6.2 without any clutch: the Omni angles that command them are inside its ranges
    theta2 = reachable[:, 1] / K[1]
    rel = reachable[:, 3] / K[3] + math.pi / 2           # u4 = rel - π/2
    assert theta2.min() >= 0.0 and theta2.max() <= 1.745
    assert rel.min() >= -0.785 and rel.max() <= 1.222
    # spans in units of the Omni's range
    assert np.ptp(q[:, 1]) / abs(K[1]) / 1.745 < 0.4
    assert np.ptp(reachable[:, 3]) / abs(K[3]) / (1.222 + 0.785) < 0.35
    # the base: ±60° stations with k1 inside the waist's ±0.96
    assert math.radians(60) / K[0] == pytest.approx(0.698, abs=0.001)
    assert math.radians(60) / K[0] < 0.75 * 0.96
