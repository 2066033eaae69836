"""The Omni's joint ranges, clamping at every range end, and the workspace check."""

from __future__ import annotations

import numpy as np
import pytest
from hypothesis import given
from hypothesis import strategies as st

from hardware.masters.omni_ranges import HOME, TOUCH_RANGES
from modelctl.kinematics.omni import fk

LO, HI = TOUCH_RANGES.bounds()


def test_ranges_are_those_of_device_facts_and_the_urdf(omni_model):
    np.testing.assert_allclose(LO, [-0.960, 0.0, -0.785, -2.531, -1.396, -2.618])
    np.testing.assert_allclose(HI, [0.960, 1.745, 1.222, 2.531, 0.960, 2.618])
    # the URDF's elbow is relative too: its limits are the same numbers
    np.testing.assert_allclose(omni_model.lower, LO)
    np.testing.assert_allclose(omni_model.upper, HI)


def test_home_is_the_inkwell():
    assert TOUCH_RANGES.contains(HOME)
    np.testing.assert_allclose(HOME[2] - HOME[1], -0.6283, atol=1e-4)   # relative elbow
    np.testing.assert_allclose(fk(HOME[:3]) * 1e3, [0.0, -66.1, -88.0], atol=0.1)


#: a pose from which every joint can reach both of its stops with the others in range
BASE = np.array([0.0, 0.8, 1.0, 0.0, 0.0, 0.0])


@pytest.mark.parametrize("i", range(6))
@pytest.mark.parametrize("end", ["lower", "upper"])
def test_clamp_at_every_range_end(i, end):
    """Past an end, the coordinate (θ3 − θ2 for the elbow) lands on that end; the others
    keep their raw values (θ3 its absolute value while θ2 moves)."""
    bound = LO[i] if end == "lower" else HI[i]
    past = bound + (-0.3 if end == "lower" else 0.3)
    raw, want = BASE.copy(), BASE.copy()
    raw[i] = past + (BASE[1] if i == 2 else 0.0)
    want[i] = bound + (BASE[1] if i == 2 else 0.0)
    assert not TOUCH_RANGES.contains(raw)
    out, clamped = TOUCH_RANGES.clamp(raw)
    assert clamped
    np.testing.assert_allclose(out, want, rtol=0, atol=1e-12)
    assert TOUCH_RANGES.contains(out)
    # exactly on the end is inside and not clamped
    out, clamped = TOUCH_RANGES.clamp(want)
    assert not clamped
    np.testing.assert_allclose(out, want, rtol=0, atol=1e-15)


def test_shoulder_clamp_keeps_absolute_elbow_unless_relative_range_is_left():
    raw = np.array([0.0, 2.0, 1.2, 0.0, 0.0, 0.0])
    out, clamped = TOUCH_RANGES.clamp(raw)
    assert clamped and out[1] == pytest.approx(1.745) and out[2] == pytest.approx(1.2)
    raw[2] = 0.0                                         # θ3 − 1.745 < −0.785
    out, _ = TOUCH_RANGES.clamp(raw)
    assert out[2] - out[1] == pytest.approx(-0.785)


def test_clamp_rejects_wrong_length():
    with pytest.raises(ValueError, match="6 Omni joint angles"):
        TOUCH_RANGES.clamp(np.zeros(5))


inside = st.tuples(*(st.floats(float(a), float(b)) for a, b in zip(LO[:3], HI[:3], strict=True)))


@given(inside)
def test_workspace_check_accepts_fk_of_joints_in_range(rel):
    theta = np.array([rel[0], rel[1], rel[2] + rel[1]])
    assert TOUCH_RANGES.reachable(fk(theta))


def test_workspace_check_rejects_out_of_reach_and_out_of_range():
    assert not TOUCH_RANGES.reachable([0.0, 0.025, -0.17 + 0.3])       # beyond L1 + L2
    # reachable by the armature, but only with the waist past its stop (θ1 = 1.3 rad)
    theta = np.array([1.3, 0.5, 0.2])
    assert not TOUCH_RANGES.reachable(fk(theta))
    batch = TOUCH_RANGES.reachable(np.stack([fk(np.array(HOME[:3])), fk(theta)]))
    np.testing.assert_array_equal(batch, [True, False])
