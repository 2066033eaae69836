"""The compiled kernels against Pinocchio, on a URDF with a scaled, offset mimic joint."""

from __future__ import annotations

import numpy as np
import pinocchio as pin
import pytest

from modelctl.kinematics.chain import Chain
from modelctl.model import RobotModel
from modelctl.safety import kernels

MIMIC = """<?xml version="1.0"?>
<robot name="mimic">
  <link name="base"/>
  <joint name="j1" type="revolute"><parent link="base"/><child link="l1"/>
    <origin xyz="0 0 0.1"/><axis xyz="0 0 1"/>
    <limit lower="-2" upper="2" velocity="1" effort="1"/></joint>
  <link name="l1"/>
  <joint name="j2" type="revolute"><parent link="l1"/><child link="l2"/>
    <origin xyz="0.2 0 0.1" rpy="0.3 0 0"/><axis xyz="0 1 0"/>
    <limit lower="-1" upper="1" velocity="1" effort="1"/></joint>
  <link name="l2"/>
  <joint name="j3" type="revolute"><parent link="l2"/><child link="l3"/>
    <origin xyz="0.3 0 0"/><axis xyz="0 1 0"/>
    <limit lower="-3" upper="3" velocity="1" effort="1"/>
    <mimic joint="j2" multiplier="2.0" offset="0.1"/></joint>
  <link name="l3"/>
  <joint name="slide" type="prismatic"><parent link="l3"/><child link="l4"/>
    <origin xyz="0.1 0 0"/><axis xyz="1 0 0"/>
    <limit lower="0" upper="0.2" velocity="1" effort="1"/></joint>
  <link name="l4"/>
</robot>
"""


@pytest.fixture(scope="module")
def mimic(tmp_path_factory) -> RobotModel:
    path = tmp_path_factory.mktemp("urdf") / "mimic.urdf"
    path.write_text(MIMIC)
    return RobotModel.from_urdf(path)


def test_forward_and_batch_follow_a_scaled_mimic_joint(mimic):
    assert mimic.nv == 3                       # j1, j2, slide: j3 follows j2
    table = kernels.pack_chain(Chain.from_model(mimic))
    nj = mimic.pin.njoints
    rng = np.random.default_rng(4)
    local = rng.normal(scale=0.1, size=(nj, 3))
    points = kernels.pack_points(np.arange(nj), local)
    pairs = kernels.pack_pairs(np.array([0, 1]), np.array([nj - 1, nj - 2]),
                               np.array([0.01, 0.02]))
    H = np.zeros((nj, 12))
    world = np.zeros((nj, 3))
    diffs = np.zeros((2, 3))
    margins = np.zeros(2)
    data = mimic.pin.createData()
    Q = mimic.sample(rng, 50)
    best, which = np.empty(50), np.empty(50, dtype=np.int64)
    kernels.batch_min(Q, table, points, pairs, best, which)
    for n, q in enumerate(Q):
        pin.forwardKinematics(mimic.pin, data, mimic.to_pinocchio(q, pin.neutral(mimic.pin)))
        expected = np.array([data.oMi[j].act(local[j]) for j in range(nj)])
        kernels.evaluate(q, table, points, pairs, H, world, diffs, margins)
        np.testing.assert_allclose(world, expected, atol=1e-12)
        d = np.linalg.norm(expected[[0, 1]] - expected[[nj - 1, nj - 2]], axis=1)
        d -= np.array([0.01, 0.02])
        np.testing.assert_allclose(margins, d, atol=1e-12)
        assert best[n] == pytest.approx(d.min(), abs=1e-12) and which[n] == np.argmin(d)
