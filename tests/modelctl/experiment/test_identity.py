"""The identity of a simulated study: equal for the same plan and files, and each
difference named (an argument, an edited settings file, the planned trials)."""

from __future__ import annotations

import shutil
from dataclasses import replace

from modelctl.experiment.grid import parse_grid
from modelctl.experiment.identity import differences, spec_digest, study_identity
from modelctl.experiment.simulate import plan_study
from modelctl.resources import ARM_URDF, shipped_urdf

STRATEGIES = ("ppc", "bpsc")


def _identity(urdf=None, seed=0, grid=(), strategies=STRATEGIES):
    points = parse_grid(list(grid), strategies)
    specs = plan_study(1, strategies, seed, points, 5.0, urdf=urdf)
    return specs, study_identity(specs, participants=1, strategies=strategies, seed=seed,
                                 points=points, duration=5.0, urdf=urdf)


def test_the_same_plan_is_the_same_study():
    specs, a = _identity()
    again, b = _identity()
    assert a == b and differences(a, b) == []
    assert [spec_digest(s) for s in specs] == [spec_digest(s) for s in again]
    assert len({spec_digest(s) for s in specs}) == len(specs)
    assert spec_digest(replace(specs[0], seed=specs[0].seed + 1)) != spec_digest(specs[0])
    assert set(a["settings"]) >= {"schunk_5dof.urdf", "schunk_5dof.toml",
                                  "schunk_5dof.teleop.toml", "schunk_5dof.scene.toml"}


def test_each_difference_is_named():
    _, a = _identity()
    _, b = _identity(seed=3, grid=["bpsc.max_speed=0.2,0.3"], strategies=("bpsc", "ppc"))
    assert differences(a, b) == [
        "--strategies ppc,bpsc there, bpsc,ppc here", "--seed 0 there, 3 here",
        "--grid not given there, bpsc.max_speed=0.2 | bpsc.max_speed=0.3 here"]
    assert differences(a, dict(a, specs="0" * 64)) == ["the planned trials differ"]
    assert differences(a, dict(a, modelctl="9.9")) == [f"modelctl {a['modelctl']} there, "
                                                       "9.9 here"]


def test_an_edited_settings_file_is_another_study(tmp_path):
    folder = shutil.copytree(shipped_urdf(ARM_URDF).parent, tmp_path / "urdf")
    urdf = str(folder / ARM_URDF)
    _, before = _identity(urdf=urdf)
    teleop = folder / "schunk_5dof.teleop.toml"
    teleop.write_text(teleop.read_text() + "\n# edited\n")
    (folder / "schunk_5dof.scene.toml").unlink()
    _, after = _identity(urdf=urdf)
    assert differences(before, after) == ["schunk_5dof.scene.toml is gone",
                                          "schunk_5dof.teleop.toml has changed"]
