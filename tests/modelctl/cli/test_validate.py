"""``modelctl validate``: exit codes, JSON shape, and one-line errors."""

from __future__ import annotations

import json
import shutil
import subprocess
import sys

import pytest

from modelctl.cli import main


def run(*args: str) -> subprocess.CompletedProcess[str]:
    return subprocess.run([sys.executable, "-m", "modelctl", *args], capture_output=True,
                          text=True, timeout=120)


def test_validate_json_shape_and_success(capsys):
    assert main(["validate", "--samples", "500", "--seed", "3", "--json"]) == 0
    out = json.loads(capsys.readouterr().out)
    assert out["samples"] == 500 and out["seed"] == 3 and out["ok"] is True
    for key in ("fk_max_error_m", "jacobian_max_error", "ik_max_error_m"):
        assert out["schunk"][key] < 1e-9
    for key in ("ik_max_error_m", "jacobian_inverse_max_error"):
        assert out["omni"][key] < 1e-9
    assert out["failed"] == []


def test_validate_text_names_each_check(capsys):
    assert main(["validate", "--samples", "200"]) == 0
    text = capsys.readouterr().out
    assert "fk_max_error_m" in text and "all checks passed" in text


def test_validate_fails_with_exit_1_naming_the_check(tmp_path, urdf_dir, capsys):
    urdf = tmp_path / "arm.urdf"
    urdf.write_text((urdf_dir / "schunk_5dof.urdf").read_text().replace(
        'origin xyz="0.082 0 0"', 'origin xyz="0.092 0 0"'))          # cutter 10 mm too long
    shutil.copy(urdf_dir / "schunk_5dof.toml", tmp_path / "arm.toml")
    assert main(["validate", "--urdf", str(urdf), "--samples", "100", "--json"]) == 1
    out = json.loads(capsys.readouterr().out)
    assert out["ok"] is False and out["failed"] == ["schunk.cutter_max_error_m"]


@pytest.mark.parametrize("args, fragment", [
    (["validate", "--urdf", "nowhere.urdf"], "no such file"),
    (["validate", "--samples", "0"], "must be at least 1"),
    (["validate", "--samples", "many"], "is not a whole number"),
    (["validate", "--bogus"], "unrecognized arguments"),
    (["frobnicate"], "invalid choice"),
])
def test_bad_input_is_one_line_and_exit_2(args, fragment):
    res = run(*args)
    assert res.returncode == 2
    lines = res.stderr.strip().splitlines()
    assert len(lines) == 1, res.stderr
    assert fragment in lines[0]
    assert "Traceback" not in res.stderr


def test_malformed_urdf_and_wrong_joints_exit_2(tmp_path, urdf_dir):
    bad = tmp_path / "bad.urdf"
    bad.write_text("<robot name='r'><link name='a'></robot>")
    res = run("validate", "--urdf", str(bad))
    assert res.returncode == 2 and "not well-formed XML" in res.stderr
    assert len(res.stderr.strip().splitlines()) == 1
    # the Omni's URDF where the arm's is expected: the joints do not match the closed form
    omni = tmp_path / "omni.urdf"
    shutil.copy(urdf_dir / "phantom_omni.urdf", omni)
    shutil.copy(urdf_dir / "schunk_5dof.toml", tmp_path / "omni.toml")
    res = run("validate", "--urdf", str(omni))
    assert res.returncode == 2
    assert "has 6 joints" in res.stderr and len(res.stderr.strip().splitlines()) == 1
