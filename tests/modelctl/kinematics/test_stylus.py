"""The stylus's pointing direction against Pinocchio on the Omni's URDF; the view frame."""

from __future__ import annotations

import numpy as np
import pytest

from modelctl.kinematics import omni
from modelctl.kinematics.stylus import ViewFrame, stylus_direction
from modelctl.model import forward


def test_the_direction_is_minus_y_of_the_pen_link_of_the_urdf(omni_model):
    ws = omni_model.workspace()
    pen = omni_model.frame_id("pen")
    rng = np.random.default_rng(4)
    lower, upper = np.array(omni_model.lower), np.array(omni_model.upper)
    for q in rng.uniform(lower, upper, size=(300, 6)):
        forward(omni_model, ws, q)
        expected = -ws.data.oMf[pen].rotation[:, 1]
        theta = omni.from_model_q(q[:3]).tolist() + q[3:].tolist()   # θ3 absolute
        assert np.allclose(stylus_direction(theta), expected, atol=1e-12)


def test_at_the_pen_grip_the_tip_points_away_from_the_user_and_down():
    # the inkwell's gimbal angles, the armature in the middle of its range
    d = stylus_direction((0.0, 0.87, 1.09, 0.0, 0.7854, 0.0))
    assert d[2] < -0.9 and -0.4 < d[1] < -0.2 and abs(d[0]) < 1e-12


def test_the_default_view_is_an_operator_behind_the_arm():
    v = ViewFrame()
    assert np.allclose(v.apply((1.0, 0.0, 0.0)), (0.0, -1.0, 0.0))   # right -> -y
    assert np.allclose(v.apply((0.0, 1.0, 0.0)), (0.0, 0.0, 1.0))    # up -> up
    assert np.allclose(v.apply((0.0, 0.0, -1.0)), (1.0, 0.0, 0.0))   # away -> away (+x)


@pytest.mark.parametrize("yaw, pitch", [(0.0, 0.0), (0.7, 0.0), (-2.0, 0.5), (3.0, -1.2)])
def test_a_view_is_a_rotation_whose_forward_is_the_viewing_direction(yaw, pitch):
    R = np.array(ViewFrame(yaw, pitch).R)
    assert np.allclose(R @ R.T, np.eye(3), atol=1e-12)
    assert np.isclose(np.linalg.det(R), 1.0)
    forward = R @ np.array([0.0, 0.0, -1.0])
    assert np.allclose(forward, [np.cos(pitch) * np.cos(yaw), np.cos(pitch) * np.sin(yaw),
                                 -np.sin(pitch)], atol=1e-12)


def test_a_view_looking_straight_down_is_refused():
    with pytest.raises(ValueError, match="pitch"):
        ViewFrame(0.0, np.pi / 2)
