"""The vectorised model FK against Pinocchio, on the shipped and on synthetic URDFs."""

from __future__ import annotations

import numpy as np
import pytest

from modelctl.kinematics.chain import Chain
from modelctl.model import RobotModel, forward, position_jacobian

# A tree with every supported joint kind and unaligned axes, to test the general code.
SYNTHETIC = """<?xml version="1.0"?>
<robot name="synthetic">
  <link name="base"/>
  <joint name="j1" type="continuous"><parent link="base"/><child link="l1"/>
    <origin xyz="0.1 -0.2 0.3" rpy="0.3 -0.2 0.5"/><axis xyz="0.6 0 0.8"/></joint>
  <link name="l1"/>
  <joint name="j2" type="prismatic"><parent link="l1"/><child link="l2"/>
    <origin xyz="0 0.25 0" rpy="0 0.7 0"/><axis xyz="0 1 1"/>
    <limit lower="-0.1" upper="0.3" velocity="1" effort="1"/></joint>
  <link name="l2"/>
  <joint name="j3" type="revolute"><parent link="l2"/><child link="l3"/>
    <origin xyz="0.3 0 0.05" rpy="-1.2 0 0.1"/><axis xyz="0 -1 0"/>
    <limit lower="-2" upper="2" velocity="1" effort="1"/></joint>
  <link name="l3"/>
  <joint name="tip_joint" type="fixed"><parent link="l3"/><child link="tip"/>
    <origin xyz="0.2 0.01 -0.03" rpy="0 0 0"/></joint>
  <link name="tip"/>
  <joint name="branch" type="revolute"><parent link="l1"/><child link="side"/>
    <origin xyz="0 0 0.1" rpy="0 0 0"/><axis xyz="1 0 0"/>
    <limit lower="-1" upper="1" velocity="1" effort="1"/></joint>
  <link name="side"/>
</robot>
"""


@pytest.fixture(scope="module")
def synthetic(tmp_path_factory) -> RobotModel:
    path = tmp_path_factory.mktemp("urdf") / "synthetic.urdf"
    path.write_text(SYNTHETIC)
    return RobotModel.from_urdf(path)


def _compare(model: RobotModel, frame: str, n: int = 200) -> None:
    chain = Chain.from_model(model)
    q = model.sample(np.random.default_rng(7), n)
    fid = model.frame_id(frame)
    joint, local = chain.frame_point(model, fid)
    points = chain.points(q, joint, local[None, :])[:, 0]
    J = chain.position_jacobian(q, joint, local)
    R, p = chain.forward(q)
    ws = model.workspace()
    for i in range(n):
        Jp = position_jacobian(model, ws, q[i], fid)
        forward(model, ws, q[i])
        np.testing.assert_allclose(points[i], ws.data.oMf[fid].translation, atol=1e-12)
        np.testing.assert_allclose(J[i], Jp, atol=1e-12)
        for j in range(1, model.pin.njoints):
            np.testing.assert_allclose(R[i, j], ws.data.oMi[j].rotation, atol=1e-12)
            np.testing.assert_allclose(p[i, j], ws.data.oMi[j].translation, atol=1e-12)


def _compare_stacked(model: RobotModel, n: int = 300) -> None:
    """The component-major layout holds the same placements as forward()."""
    chain = Chain.from_model(model)
    q = model.sample(np.random.default_rng(8), n)
    R, p = chain.forward(q)
    H = chain.stacked_into(q, np.empty((chain.njoints, 4, 3, n)))
    np.testing.assert_allclose(H[:, :3].transpose(3, 0, 2, 1), R, atol=1e-13)
    np.testing.assert_allclose(H[:, 3].transpose(2, 0, 1), p, atol=1e-13)


def test_stacked_layout_matches(arm, omni_model, synthetic):
    for model in (arm, omni_model, synthetic):
        _compare_stacked(model)


def test_chain_matches_pinocchio_on_the_arm(arm):
    _compare(arm, "cutter_tip")


def test_chain_matches_pinocchio_on_the_omni(omni_model):
    _compare(omni_model, "stylus")


def test_chain_matches_pinocchio_on_a_synthetic_tree(synthetic):
    assert synthetic.pin.nq == synthetic.nv + 1      # the continuous joint is (cos, sin)
    assert np.isinf(synthetic.lower[0]) and np.isinf(synthetic.upper[0])
    _compare(synthetic, "tip")
    _compare(synthetic, "side")
