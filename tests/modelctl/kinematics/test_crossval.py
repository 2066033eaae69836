"""Cross-validation: the shipped models agree; a wrong model is caught and named."""

from __future__ import annotations

import shutil

import numpy as np
import pytest

from modelctl.config import load_config
from modelctl.errors import URDFError
from modelctl.kinematics.crossval import TOLERANCE, validate_omni, validate_schunk
from modelctl.model import RobotModel


def test_shipped_arm_agrees_with_the_thesis(arm):
    cfg = load_config(arm.urdf.path, required=True)
    report = validate_schunk(arm, cfg, arm.sample(np.random.default_rng(1), 3000))
    assert report.ok, report.errors
    assert set(report.errors) >= {"fk_max_error_m", "jacobian_max_error", "ik_max_error_m"}
    assert all(v < TOLERANCE for v in report.errors.values())


def test_shipped_omni_agrees_with_the_thesis(omni_model):
    cfg = load_config(omni_model.urdf.path, required=True)
    report = validate_omni(omni_model, cfg, omni_model.sample(np.random.default_rng(1), 3000))
    assert report.ok, report.errors
    assert {"ik_max_error_m", "jacobian_inverse_max_error"} <= set(report.errors)


def _edited_copy(urdf_dir, tmp_path, name: str, old: str, new: str) -> RobotModel:
    urdf = tmp_path / name
    text = (urdf_dir / name).read_text()
    assert old in text
    urdf.write_text(text.replace(old, new))
    shutil.copy((urdf_dir / name).with_suffix(".toml"), urdf.with_suffix(".toml"))
    return RobotModel.from_urdf(urdf)


def test_a_wrong_link_length_fails_fk(urdf_dir, tmp_path):
    """a4 one millimetre too long in the URDF: the FK and Jacobian checks fail."""
    model = _edited_copy(urdf_dir, tmp_path, "schunk_5dof.urdf", 'origin xyz="0.1803 0 0"',
                         'origin xyz="0.1813 0 0"')
    report = validate_schunk(model, load_config(model.urdf.path), model.sample(
        np.random.default_rng(0), 200))
    assert "fk_max_error_m" in report.failed and "jacobian_max_error" in report.failed
    assert 0.9e-3 < report.errors["fk_max_error_m"] <= 1e-3 + 1e-12  # one component of 1 mm


def test_a_wrong_twist_fails(urdf_dir, tmp_path):
    model = _edited_copy(urdf_dir, tmp_path, "schunk_5dof.urdf",
                         '<origin xyz="0 0 0.268" rpy="-1.5707963267948966 0 0"/>',
                         '<origin xyz="0 0 0.268" rpy="1.5707963267948966 0 0"/>')
    report = validate_schunk(model, load_config(model.urdf.path), model.sample(
        np.random.default_rng(0), 200))
    assert not report.ok


def test_a_wrong_omni_offset_fails(urdf_dir, tmp_path):
    model = _edited_copy(urdf_dir, tmp_path, "phantom_omni.urdf", 'xyz="0 0.025 -0.170"',
                         'xyz="0 0.025 -0.171"')
    report = validate_omni(model, load_config(model.urdf.path), model.sample(
        np.random.default_rng(0), 200))
    assert report.failed == ["fk_max_error_m"]


def test_joint_count_mismatch(urdf_dir, tmp_path, omni_model):
    with pytest.raises(URDFError, match="no \\[analytic\\] kind = \"schunk-dh\""):
        validate_schunk(omni_model, load_config(omni_model.urdf.path), np.zeros((1, 6)))
    urdf = tmp_path / "arm.urdf"
    urdf.write_text((urdf_dir / "schunk_5dof.urdf").read_text().replace(
        '<joint name="joint5" type="revolute">', '<joint name="joint5" type="fixed">'))
    shutil.copy(urdf_dir / "schunk_5dof.toml", tmp_path / "arm.toml")
    model = RobotModel.from_urdf(urdf)
    with pytest.raises(URDFError, match="has 4 joints"):
        validate_schunk(model, load_config(urdf), np.zeros((1, 4)))
