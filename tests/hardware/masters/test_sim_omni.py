"""The simulated Omni: posing by joints and by stylus point, clamping, buttons, readings."""

from __future__ import annotations

import numpy as np
import pytest
from hypothesis import given
from hypothesis import strategies as st

from hardware.masters import MasterInputError, SimOmni
from hardware.masters.omni_ranges import HOME, TOUCH_RANGES
from hardware.masters.sim_omni import GIMBAL_NOISE, QUANTUM
from modelctl.clock import SimClock
from modelctl.kinematics.omni import to_model_q
from modelctl.model import forward, frame_position
from modelctl.seams import CUT, DEADMAN, Master

LO, HI = TOUCH_RANGES.bounds()
# keep 1e-3 rad off the stops so that the IK's rounding cannot clamp
armature = st.tuples(*(st.floats(float(a) + 1e-3, float(b) - 1e-3)
                       for a, b in zip(LO[:3], HI[:3], strict=True)))


def raw(rel: tuple[float, float, float]) -> np.ndarray:
    return np.array([rel[0], rel[1], rel[2] + rel[1]])


def test_is_a_master_at_home():
    clock = SimClock(start=2.5)
    m = SimOmni(clock)
    assert isinstance(m, Master) and m.n_joints == 6
    s = m.read()
    assert s.time == 2.5 and s.buttons == 0
    np.testing.assert_array_equal(s.joints, HOME)


def test_stylus_matches_the_pinocchio_model(omni_model):
    """P by the closed form equals the URDF's "stylus" frame (independent code)."""
    m = SimOmni(SimClock())
    ws = omni_model.workspace()
    for theta in ([0.3, 0.9, 0.5], HOME[:3], [-0.7, 0.2, -0.4]):
        m.set_joints(theta)
        forward(omni_model, ws, np.r_[to_model_q(m.joints[:3]), m.joints[3:]])
        np.testing.assert_allclose(m.stylus(), frame_position(omni_model, ws,
                                                              omni_model.frame_id("stylus")),
                                   atol=1e-12)


@given(armature)
def test_stylus_round_trip(rel):
    """set_joints -> stylus() -> set_stylus gives the same angles, unclamped."""
    m = SimOmni(SimClock())
    theta = raw(rel)
    assert not m.set_joints(theta)
    p = m.stylus()
    m.set_joints(HOME)
    assert not m.set_stylus(p)
    np.testing.assert_allclose(m.joints[:3], theta, atol=1e-9)
    np.testing.assert_allclose(m.stylus(), p, atol=1e-12)
    np.testing.assert_array_equal(m.joints[3:], HOME[3:])        # the gimbal is kept


@pytest.mark.parametrize("i", range(6))
def test_set_joints_clamps_at_both_ends(i):
    m = SimOmni(SimClock())
    base = np.array([0.0, 0.8, 1.0, 0.0, 0.0, 0.0])
    for bound, past in ((LO[i], LO[i] - 0.5), (HI[i], HI[i] + 0.5)):
        target = base.copy()
        target[i] = past + (base[1] if i == 2 else 0.0)
        assert m.set_joints(target)
        got = m.joints
        value = got[2] - got[1] if i == 2 else got[i]
        assert value == pytest.approx(bound, abs=1e-12)
        assert m.read().joints[i] == pytest.approx(got[i])


def test_set_stylus_out_of_reach_stops_on_the_reach_sphere():
    m = SimOmni(SimClock())
    shoulder = np.array([0.0, 0.025, -0.170])
    assert m.set_stylus(shoulder + np.array([0.0, 0.0, 0.5]))   # straight toward the user
    # pulled onto L1 + L2 = 0.27 m, then the elbow stops at its relative limit 1.222 rad,
    # where the interior angle is 1.222 + π/2: r = 2 L sin(angle / 2)
    theta = m.joints
    assert theta[2] - theta[1] == pytest.approx(1.222)
    assert theta[0] == pytest.approx(0.0, abs=1e-12)
    r = 2 * 0.135 * np.sin((1.222 + np.pi / 2) / 2)
    assert np.linalg.norm(m.stylus() - shoulder) == pytest.approx(r, abs=1e-9)
    assert TOUCH_RANGES.contains(theta)


def test_set_stylus_outside_the_joint_ranges_is_clamped():
    m = SimOmni(SimClock())
    p = np.array([-np.sin(1.3) * 0.2, 0.0, np.cos(1.3) * 0.2 - 0.17])   # waist 1.3 rad > 0.96
    assert m.set_stylus(p)
    assert m.joints[0] == pytest.approx(-0.96) or m.joints[0] == pytest.approx(0.96)
    assert not m.reachable(p)
    assert m.reachable(m.stylus())


@pytest.mark.parametrize("bad", [[0.0, 0.1], [0.0, np.nan, 0.0], [0.0] * 7])
def test_set_joints_rejects_bad_input(bad):
    with pytest.raises(MasterInputError, match="3 or 6 finite angles"):
        SimOmni(SimClock()).set_joints(bad)


def test_set_stylus_rejects_bad_input():
    with pytest.raises(MasterInputError, match="3 finite numbers"):
        SimOmni(SimClock()).set_stylus([0.0, np.inf, 0.0])


def test_buttons():
    m = SimOmni(SimClock())
    m.press(DEADMAN)
    s = m.read()
    assert s.deadman and not s.cut and s.buttons == DEADMAN
    m.press(CUT)
    assert m.read().buttons == DEADMAN | CUT
    m.release(DEADMAN)
    s = m.read()
    assert s.cut and not s.deadman
    m.set_buttons(0)
    assert m.read().buttons == 0
    for bad in (-1, 16, 1.0, True, "2"):
        with pytest.raises(MasterInputError, match="integer mask"):
            m.set_buttons(bad)
        with pytest.raises(MasterInputError, match="integer mask"):
            m.press(bad)


def test_readings_follow_the_clock():
    clock = SimClock()
    m = SimOmni(clock)
    for t in (0.001, 0.002, 0.5):
        clock.sleep_until(t)
        assert m.read().time == t


def run(seed: int, **options) -> np.ndarray:
    clock = SimClock()
    m = SimOmni(clock, seed=seed, **options)
    out = []
    for k in range(200):
        clock.sleep_until(k * 1e-3)
        m.set_joints([0.3 * np.sin(k * 0.01), 0.8, 0.9, 0.1, 0.2, 0.3])
        out.append(m.read().copy().joints)
    return np.array(out)


def test_exact_by_default_and_deterministic_with_noise():
    exact = run(0)
    np.testing.assert_array_equal(exact[:, 1:], np.tile([0.8, 0.9, 0.1, 0.2, 0.3], (200, 1)))
    a, b = run(7, realistic=True), run(7, realistic=True)
    np.testing.assert_array_equal(a, b)
    assert not np.array_equal(a, run(8, realistic=True))


def test_sensor_realism():
    exact = run(3)
    noisy = run(3, realistic=True)
    steps = noisy[:, :3] / QUANTUM
    np.testing.assert_allclose(steps, np.round(steps), atol=1e-6)        # on the grid
    assert np.max(np.abs(noisy[:, :3] - exact[:, :3])) <= QUANTUM / 2 + 1e-12
    err = noisy[:, 3:] - exact[:, 3:]
    assert 0.8 * GIMBAL_NOISE < err.std() < 1.2 * GIMBAL_NOISE
    assert abs(err.mean()) < 3 * GIMBAL_NOISE / np.sqrt(err.size) * 2
    with pytest.raises(MasterInputError, match=">= 0"):
        SimOmni(SimClock(), gimbal_noise=-1.0)


class _Push:
    """A hand that puts the stylus ``x`` (m) from the intent, and records what it was
    given."""

    def __init__(self, x: tuple[float, float, float]) -> None:
        self.x = np.array(x)
        self.calls: list[tuple[float, np.ndarray, tuple[float, float, float]]] = []

    def step(self, t, force, intent):
        self.calls.append((t, force.copy(), intent))
        return self.x


def test_a_hand_displaces_the_stylus_by_the_jacobian_inverse() -> None:
    """The reading's stylus point is the posed one moved by the hand's displacement (the
    damped inverse leaves (λ/σ)² of it); the hand is given the pose's own point and the
    force rendered at the reading before; without motors or without a hand the pose is
    the one given."""
    from hardware.masters.force import ForceLimits
    from modelctl.kinematics.omni import fk

    clock = SimClock()
    m = SimOmni(clock)
    pose = np.array(HOME, dtype=float)
    m.set_joints(pose)
    push = _Push((0.0004, -0.0003, 0.0002))
    m.hold(push)
    assert np.array_equal(m.read().joints, pose)      # no motors: the hand is not asked
    m.enable_force(ForceLimits())
    m.render_force(np.array([0.0, 1.0, 0.0]), clock.now())
    got = m.read().joints.copy()
    moved = fk(got[:3]) - fk(pose[:3])
    assert moved == pytest.approx(push.x, abs=3e-6)   # first order, damped: within 3 µm
    assert np.array_equal(got[3:], pose[3:])          # the gimbal is not displaced
    _t, force, intent = push.calls[-1]
    assert intent == pytest.approx(fk(pose[:3]).tolist(), abs=1e-12)
    assert not force.any()                            # nothing rendered before this reading
    clock.sleep(0.001)
    rendered = m.rendered_force().copy()
    m.read()
    assert np.array_equal(push.calls[-1][1], rendered)
    m.hold(None)
    assert np.array_equal(m.read().joints, pose)
