"""``modelctl verify-spheres``: exit codes, JSON keys, failure report, one-line errors."""

from __future__ import annotations

import json
import shutil
import subprocess
import sys
from pathlib import Path

import pytest

from modelctl.cli import main

# the J1 module's flat-top cover (issue 10, part 4; was radius 0.065 by eq. 8.1)
J1_ENTRY = ('link = "base_link"\ncentres = [[0.0, 0.0, 0.014], [0.0, 0.0, 0.094]]\n'
            'radii = [0.0600, 0.0888]')
J1_SHRUNK = ('link = "base_link"\ncentres = [[0.0, 0.0, 0.0289], [0.0, 0.0, 0.08], '
             '[0.0, 0.0, 0.1311]]\nradius = 0.030')


@pytest.fixture(autouse=True)
def cache_dir(tmp_path_factory, monkeypatch) -> Path:
    """The proof cache of these runs: a folder of the test session, not the user's."""
    folder = tmp_path_factory.mktemp("proof_cache")
    monkeypatch.setenv("MODELCTL_CACHE_DIR", str(folder))
    return folder


def run(*args: str) -> subprocess.CompletedProcess[str]:
    return subprocess.run([sys.executable, "-m", "modelctl", *args], capture_output=True,
                          text=True, timeout=120)


def copy_arm(tmp_path: Path, urdf_dir: Path, toml: str | None) -> Path:
    shutil.copy(urdf_dir / "schunk_5dof.urdf", tmp_path / "arm.urdf")
    if toml is not None:
        (tmp_path / "arm.toml").write_text(toml)
    return tmp_path / "arm.urdf"


def test_shipped_model_passes_with_json(capsys):
    assert main(["verify-spheres", "--samples", "2000", "--seed", "4", "--json"]) == 0
    out = json.loads(capsys.readouterr().out)
    for key in ("samples", "missed_collisions", "false_alarm_rate", "enclosure_ok"):
        assert key in out
    assert out["samples"] == 2000 and out["seed"] == 4
    assert out["missed_collisions"] == 0 and out["enclosure_ok"] is True and out["ok"] is True
    assert 0.0 < out["false_alarm_rate"] < 1.0
    assert out["worst_missed"] is None and out["failures"] == []
    assert out["crosscheck"]["consistent"] is True
    assert out["conservativeness"]["violations"] == 0
    assert len(out["enclosure"]) == 12
    assert all(e["status"] == "enclosed" and e["slack_m"] < 0 for e in out["enclosure"])
    assert set(out["enclosure_worst_slack_m"]) == {"base_link", "link1", "link2", "link3",
                                                   "link4", "link5"}


def test_text_output_names_each_figure(capsys):
    assert main(["verify-spheres", "--samples", "500"]) == 0
    text = capsys.readouterr().out
    for fragment in ("missed collisions     0", "false alarms", "enclosed", "coal vs python-fcl",
                     "worst slack per link", "no missed collisions"):
        assert fragment in text


def test_shrunk_model_fails_with_exit_1(tmp_path, urdf_dir, capsys):
    text = (urdf_dir / "schunk_5dof.toml").read_text()
    assert J1_ENTRY in text
    urdf = copy_arm(tmp_path, urdf_dir, text.replace(J1_ENTRY, J1_SHRUNK))
    assert main(["verify-spheres", "--urdf", str(urdf), "--samples", "1500", "--json"]) == 1
    out = json.loads(capsys.readouterr().out)
    assert out["ok"] is False and out["enclosure_ok"] is False
    assert out["missed_collisions"] > 0
    assert out["worst_missed"]["depth_m"] > 0 and len(out["worst_missed"]["q"]) == 5
    bad = [e for e in out["enclosure"] if not e["ok"]]
    assert [e["name"] for e in bad] == ["base_link/j1_module"]
    assert bad[0]["status"] == "not enclosed" and len(bad[0]["counterexample_m"]) == 3
    assert any("base_link/j1_module" in f for f in out["failures"])


def test_shrunk_model_text_prints_worst_configuration(tmp_path, urdf_dir):
    text = (urdf_dir / "schunk_5dof.toml").read_text()
    urdf = copy_arm(tmp_path, urdf_dir, text.replace(J1_ENTRY, J1_SHRUNK))
    res = run("verify-spheres", "--urdf", str(urdf), "--samples", "1500")
    assert res.returncode == 1
    assert "FAILED: base_link/j1_module not enclosed" in res.stdout
    assert "worst q = [" in res.stdout
    lines = res.stderr.strip().splitlines()
    assert len(lines) == 1 and "base_link/j1_module" in lines[0]


@pytest.mark.parametrize("args, fragment", [
    (["verify-spheres", "--urdf", "nowhere.urdf"], "no such file"),
    (["verify-spheres", "--samples", "0"], "must be at least 1"),
    (["verify-spheres", "--seed", "x"], "invalid int value"),
])
def test_bad_input_is_one_line_and_exit_2(args, fragment):
    res = run(*args)
    assert res.returncode == 2
    lines = res.stderr.strip().splitlines()
    assert len(lines) == 1, res.stderr
    assert fragment in lines[0] and "Traceback" not in res.stderr


def test_configuration_without_self_collision_is_exit_2(tmp_path, urdf_dir):
    urdf = copy_arm(tmp_path, urdf_dir, '[model]\ntool_frame = "tcp"\n')
    res = run("verify-spheres", "--urdf", str(urdf), "--samples", "10")
    assert res.returncode == 2
    lines = res.stderr.strip().splitlines()
    assert len(lines) == 1 and "no [self_collision] section" in lines[0], res.stderr
    # and with no configuration beside the URDF at all
    res = run("verify-spheres", "--urdf", str(copy_arm(tmp_path / "..", urdf_dir, None)))
    assert res.returncode == 2 and len(res.stderr.strip().splitlines()) == 1


def test_proofs_are_cached_and_a_changed_model_is_proven_anew(tmp_path, urdf_dir, cache_dir,
                                                             capsys):
    """The second run reads the enclosure and pruning proofs back and reports the same;
    shrunk spheres (a new key) are proven anew and fail as without the cache."""
    urdf = copy_arm(tmp_path, urdf_dir, (urdf_dir / "schunk_5dof.toml").read_text())
    args = ["verify-spheres", "--urdf", str(urdf), "--samples", "300", "--json"]
    assert main(args) == 0
    first = json.loads(capsys.readouterr().out)
    assert first["proof_cache"]["read"] == 0 and first["proof_cache"]["written"] == 13
    assert main(args) == 0
    second = json.loads(capsys.readouterr().out)
    assert second["proof_cache"] == {"folder": str(cache_dir), "read": 13, "written": 0}
    for key in ("enclosure", "sphere_pairs", "candidate_pairs", "false_alarm_rate"):
        assert second[key] == first[key]
    text = (tmp_path / "arm.toml").read_text()
    (tmp_path / "arm.toml").write_text(text.replace(J1_ENTRY, J1_SHRUNK))
    assert main(args) == 1
    shrunk = json.loads(capsys.readouterr().out)
    # the J1 module's certificate is new (the pruning entry may already hold its pairs:
    # it keeps every pair this process proved for the tree)
    assert shrunk["enclosure_ok"] is False and shrunk["proof_cache"]["written"] >= 1
    assert main([*args, "--no-cache"]) == 1
    assert json.loads(capsys.readouterr().out)["enclosure"] == shrunk["enclosure"]
