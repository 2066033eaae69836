"""The model: loading, limits, frames, collision geometry, workspace reuse, input checks."""

from __future__ import annotations

import numpy as np
import pytest

from modelctl.errors import InputError, URDFError
from modelctl.model import (
    RobotModel,
    forward,
    frame_jacobian,
    frame_pose,
    frame_position,
    position_jacobian,
)


def test_arm_joints_and_limits(arm):
    """Names and limits as written in the URDF (device-facts §6.1)."""
    assert arm.joint_names == ("joint1", "joint2", "joint3", "joint4", "joint5")
    assert arm.nv == 5
    np.testing.assert_allclose(arm.lower, [-3.1416, -1.97, -1.97, -1.97, -3.1416])
    np.testing.assert_allclose(arm.upper, [3.1416, 1.97, 1.97, 1.97, 3.1416])
    np.testing.assert_allclose(arm.velocity_limit, [0.42, 0.42, 0.44, 0.44, 0.44])
    np.testing.assert_allclose(arm.effort_limit, [176, 176, 41.6, 41.6, 9.6])
    with pytest.raises(ValueError):
        arm.lower[0] = 0.0  # read-only


def test_omni_joints_and_limits(omni_model):
    assert omni_model.joint_names == ("waist", "shoulder", "elbow", "yaw", "pitch", "roll")
    np.testing.assert_allclose(omni_model.lower[:3], [-0.96, 0.0, -0.785])
    np.testing.assert_allclose(omni_model.upper[:3], [0.96, 1.745, 1.222])


def test_collision_geometry_is_named_after_the_urdf(arm):
    names = [o.name for o in arm.geometry.geometryObjects]
    assert names == ["base_link/j1_module", "link1/connector", "link1/j2_housing",
                     "link2/link2_tube",
                     "link2/j3_housing", "link3/link3_tube", "link3/j4_housing", "link4/prl60",
                     "link5/fts", "link5/gripper_body", "link5/fingers", "link5/cutter"]


def test_zero_configuration_matches_the_dh_geometry(arm):
    """At q = 0 the arm points along +x at height d1: tcp at (a2 + a3 + a4, 0, d1)."""
    ws = arm.workspace()
    forward(arm, ws, np.zeros(5))
    np.testing.assert_allclose(frame_position(arm, ws, arm.frame_id("tcp")),
                               [0.190 + 0.170 + 0.3623, 0.0, 0.268], atol=1e-12)
    np.testing.assert_allclose(frame_position(arm, ws, arm.frame_id("cutter_tip")),
                               [0.190 + 0.170 + 0.3623 + 0.082, 0.0, 0.268], atol=1e-12)
    # tcp axes at q = 0: x along the approach, z = DH z5 = z4 (world z)
    np.testing.assert_allclose(frame_pose(arm, ws, arm.frame_id("tcp"))[:3, :3], np.eye(3),
                               atol=1e-12)


def test_workspace_is_reused_and_independent(arm):
    ws1, ws2 = arm.workspace(), arm.workspace()
    fid = arm.frame_id("tcp")
    forward(arm, ws1, np.array([0.5, 0.1, 0.2, 0.3, 0.0]))
    forward(arm, ws2, np.zeros(5))
    p1 = frame_position(arm, ws1, fid)
    forward(arm, ws1, np.zeros(5))
    np.testing.assert_allclose(frame_position(arm, ws1, fid), frame_position(arm, ws2, fid))
    assert not np.allclose(p1, frame_position(arm, ws1, fid))


def test_frame_jacobian_reference_and_shape(arm):
    ws = arm.workspace()
    q = np.array([0.3, -0.2, 0.4, 0.1, 0.7])
    J = frame_jacobian(arm, ws, q, arm.frame_id("tcp"))
    assert J.shape == (6, 5)
    np.testing.assert_allclose(position_jacobian(arm, ws, q, arm.frame_id("tcp")), J[:3])
    # the angular part of joint 1 is the world z axis in a world-aligned frame
    np.testing.assert_allclose(J[3:, 0], [0.0, 0.0, 1.0], atol=1e-12)


@pytest.mark.parametrize("bad, fragment", [
    ([0.0] * 4, "needs 5 joint values"),
    ([0.0] * 6, "needs 5 joint values"),
    ([[0.0] * 5], "shape"),
    ([0, 0, np.nan, 0, 0], "non-finite values for joint3"),
    ([0, 0, 0, np.inf, 0], "non-finite values for joint4"),
    ("abc", "must be 5 numbers"),
])
def test_check_q_rejects_bad_input(arm, bad, fragment):
    with pytest.raises(InputError, match=fragment):
        arm.check_q(bad)


def test_unknown_frame(arm):
    with pytest.raises(URDFError, match="has no frame 'gripper'"):
        arm.frame_id("gripper")


def test_samples_lie_inside_the_limits(arm):
    q = arm.sample(np.random.default_rng(0), 1000)
    assert q.shape == (1000, 5)
    assert all(arm.within_limits(x) for x in q)


def test_pinocchio_errors_become_one_line(tmp_path):
    """A file our checks accept but Pinocchio rejects (unsupported geometry) is reported."""
    path = tmp_path / "odd.urdf"
    path.write_text('<robot name="r"><link name="a"><collision><geometry><mesh filename='
                    '"missing.stl"/></geometry></collision></link><link name="b"/>'
                    '<joint name="j" type="continuous"><parent link="a"/><child link="b"/>'
                    '</joint></robot>')
    with pytest.raises(URDFError) as info:
        RobotModel.from_urdf(path)
    assert "\n" not in str(info.value)
