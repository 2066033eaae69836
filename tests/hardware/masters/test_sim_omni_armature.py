"""The simulated Omni's cheap per-cycle setter poses it exactly as ``set_joints`` does."""

from __future__ import annotations

import math

import numpy as np
import pytest

from hardware.masters import MasterInputError, SimOmni
from hardware.masters.omni_ranges import TOUCH_RANGES
from modelctl.clock import SimClock

LO, HI = TOUCH_RANGES.bounds()


def test_set_armature_is_set_joints_of_three_angles_bit_for_bit():
    rng = np.random.default_rng(0)
    fast, generic = SimOmni(SimClock()), SimOmni(SimClock())
    for _ in range(2000):
        # the relative ranges widened by a quarter on each side: inside, at and past a stop
        rel = rng.uniform(LO[:3] - 0.25 * (HI[:3] - LO[:3]), HI[:3] + 0.25 * (HI[:3] - LO[:3]))
        theta = [float(rel[0]), float(rel[1]), float(rel[1] + rel[2])]
        fast.set_armature(*theta)
        generic.set_joints(np.array(theta))
        assert np.array_equal(fast.joints, generic.joints)
        assert TOUCH_RANGES.contains(fast.joints)


def test_set_armature_keeps_the_gimbal_and_refuses_non_finite_angles():
    omni = SimOmni(SimClock())
    gimbal = omni.joints[3:]
    omni.set_armature(0.1, 0.5, 0.7)
    assert np.array_equal(omni.joints[3:], gimbal)
    before = omni.joints
    for bad in (math.nan, math.inf):
        with pytest.raises(MasterInputError, match="finite"):
            omni.set_armature(0.1, bad, 0.7)
    assert np.array_equal(omni.joints, before)
