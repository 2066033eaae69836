"""FramePoints (compiled kinematics) against Pinocchio, on every shipped and test URDF."""

from __future__ import annotations

import numpy as np
import pytest

from modelctl.kinematics.points import FramePoints
from modelctl.model import RobotModel, forward, frame_position
from modelctl.resources import ARM_URDF, OMNI_URDF, shipped_urdf


@pytest.mark.parametrize("urdf", [ARM_URDF, OMNI_URDF])
def test_frame_origins_match_pinocchio(urdf: str) -> None:
    m = RobotModel.from_urdf(shipped_urdf(urdf))
    ws = m.workspace()
    frames = [f for f in range(len(m.pin.frames)) if m.pin.frames[f].parentJoint > 0][-4:]
    fp = FramePoints(m, frames)
    rng = np.random.default_rng(3)
    lo = np.where(np.isfinite(m.lower), m.lower, -np.pi)
    hi = np.where(np.isfinite(m.upper), m.upper, np.pi)
    for q in rng.uniform(lo, hi, size=(200, m.nv)):
        got = fp.evaluate(q)
        forward(m, ws, q)
        want = np.array([frame_position(m, ws, f) for f in frames])
        np.testing.assert_allclose(got, want, atol=1e-12)
