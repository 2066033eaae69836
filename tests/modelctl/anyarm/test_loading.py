"""ROS-style URDFs load with their meshes; the error paths name the file and the fix."""

from __future__ import annotations

import shutil

import numpy as np
import pytest

from modelctl.cli import main
from modelctl.config import load_config
from modelctl.errors import ConfigError, URDFError
from modelctl.kinematics.chain import Chain
from modelctl.model import RobotModel, forward

from .conftest import ARMS


def test_both_arms_load_with_their_meshes(share):
    ur5 = RobotModel.from_urdf(share / "example-robot-data" / ARMS["ur5"])
    assert ur5.nv == 6
    assert sum(type(o.geometry).__name__.startswith("BVH") for o in
               ur5.geometry.geometryObjects) == 7
    panda = RobotModel.from_urdf(share / "example-robot-data" / ARMS["panda"])
    # 7 arm joints and finger 1; finger 2 mimics finger 1 and has no value of its own
    assert panda.nv == 8 and panda.joint_names[-1] == "panda_finger_joint1"
    locked = RobotModel.from_urdf(share / "example-robot-data" / ARMS["panda"],
                                  lock={"panda_finger_joint1": 0.02})
    assert locked.nv == 7 and locked.locked == {"panda_finger_joint1": 0.02,
                                                "panda_finger_joint2": 0.02}


def test_mimic_joint_follows_its_leader(share):
    panda = RobotModel.from_urdf(share / "example-robot-data" / ARMS["panda"])
    ws = panda.workspace()
    q = np.zeros(8)
    for opening in (0.0, 0.03):
        q[7] = opening
        forward(panda, ws, q)
        left = ws.data.oMf[panda.frame_id("panda_leftfinger")].translation
        right = ws.data.oMf[panda.frame_id("panda_rightfinger")].translation
        # the fingers move apart symmetrically (axis +y and -y of the hand, multiplier 1)
        assert np.linalg.norm(left - right) == pytest.approx(2 * opening, abs=1e-12)
    chain = Chain.from_model(panda)
    Q = panda.sample(np.random.default_rng(3), 20)
    _, p = chain.forward(Q)
    for n, qn in enumerate(Q):
        forward(panda, ws, qn)
        for j in range(1, panda.pin.njoints):
            np.testing.assert_allclose(p[n, j], ws.data.oMi[j].translation, atol=1e-12)


def test_missing_package_names_the_mesh_and_the_option(share, tmp_path, capsys):
    urdf = tmp_path / "ur5.urdf"
    shutil.copy(share / "example-robot-data" / ARMS["ur5"], urdf)
    with pytest.raises(URDFError, match=r"base\.stl' of link 'base_link'.*--package-dir"):
        RobotModel.from_urdf(urdf)
    # a wrong package directory is named in the message
    assert main(["fk", "--urdf", str(urdf), "--package-dir", str(tmp_path),
                 "--q", "0", "0", "0", "0", "0", "0"]) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and str(tmp_path) in err[0] and "--package-dir DIR" in err[0]
    # the right one loads
    assert main(["fk", "--urdf", str(urdf), "--package-dir", str(share),
                 "--q", "0", "0", "0", "0", "0", "0"]) == 0
    assert "ee_link" in capsys.readouterr().out      # the last link of the chain


def test_missing_relative_mesh(tmp_path):
    (tmp_path / "arm.urdf").write_text(
        '<robot name="a"><link name="b"><collision><geometry><mesh filename="meshes/b.stl"/>'
        '</geometry></collision></link><link name="c"/><joint name="j" type="revolute">'
        '<parent link="b"/><child link="c"/><axis xyz="0 0 1"/>'
        '<limit lower="-1" upper="1" velocity="1" effort="1"/></joint></robot>')
    with pytest.raises(URDFError, match=r"'meshes/b\.stl' of link 'b' is not found"):
        RobotModel.from_urdf(tmp_path / "arm.urdf")


def test_spheres_naming_a_link_the_urdf_lacks(urdf_dir, tmp_path, capsys):
    shutil.copy(urdf_dir / "schunk_5dof.urdf", tmp_path / "arm.urdf")
    (tmp_path / "arm.toml").write_text(
        '[self_collision]\n[[self_collision.spheres]]\nlink = "gripper"\n'
        'centres = [[0.0, 0.0, 0.0]]\nradii = [0.05]\n')
    assert main(["verify-spheres", "--urdf", str(tmp_path / "arm.urdf"),
                 "--samples", "10"]) == 2
    err = capsys.readouterr().err
    assert "has no link 'gripper'" in err and "spheres fit" in err


def test_lock_names_an_unknown_joint(urdf_dir, tmp_path):
    shutil.copy(urdf_dir / "schunk_5dof.urdf", tmp_path / "arm.urdf")
    with pytest.raises(URDFError, match="cannot lock 'joint9'"):
        RobotModel.from_urdf(tmp_path / "arm.urdf", lock={"joint9": 0.0})
    (tmp_path / "arm.toml").write_text("[model]\nlock = 3\n")
    with pytest.raises(ConfigError, match=r"\[model\] lock"):
        load_config(tmp_path / "arm.urdf")


def test_validate_without_closed_form(share, capsys):
    urdf = share / "example-robot-data" / ARMS["panda"]
    assert main(["validate", "--urdf", str(urdf), "--samples", "50"]) == 0
    out = capsys.readouterr().out
    assert "no closed form to compare with" in out and "jacobian_linear_vs_fd" in out
