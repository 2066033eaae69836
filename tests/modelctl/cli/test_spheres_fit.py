"""``modelctl spheres fit`` on the shipped arm: re-fitting never makes a model worse, and a
better one replaces it."""

from __future__ import annotations

import json
import shutil

from modelctl.cli import main
from modelctl.config import load_config

#: small, to keep the test short; the recorded re-fit uses the defaults (docs/performance.md)
ARGS = ["--samples", "200", "--max-spheres", "12", "--json"]


def test_refit_keeps_the_better_hand_tuned_model_unless_replace(tmp_path, urdf_dir, capsys):
    for name in ("schunk_5dof.urdf", "schunk_5dof.toml"):
        shutil.copy(urdf_dir / name, tmp_path / name)
    toml = tmp_path / "schunk_5dof.toml"
    before = toml.read_bytes()
    # spheres only (no exact pairs) and few of them: worse than the hand-tuned model
    spheres_only = [*ARGS, "--exact-budget", "0"]
    assert main(["spheres", "fit", "--urdf", str(tmp_path / "schunk_5dof.urdf"),
                 *spheres_only]) == 0
    out = json.loads(capsys.readouterr().out)
    # judged on the same samples: the hand-tuned model rejects fewer free configurations
    assert out["exact"] == []
    assert out["kept_existing"] is True and out["written"] is False
    assert out["existing"]["missed"] == 0 and out["missed_on_fit_samples"] == 0
    assert out["existing"]["false_alarm_rate"] < out["false_alarm_rate_with_exact_on_fit_samples"]
    assert toml.read_bytes() == before                      # nothing written
    # --replace writes the fitted model all the same (the user's call)
    assert main(["spheres", "fit", "--urdf", str(tmp_path / "schunk_5dof.urdf"), *spheres_only,
                 "--replace"]) == 0
    out = json.loads(capsys.readouterr().out)
    assert out["kept_existing"] is False and out["written"] is True
    assert toml.read_bytes() != before and b"[arm]" in toml.read_bytes()   # other sections kept
    # with the exact pairs (the default) the fit beats that spheres-only model and writes
    # itself; the written pairs and safety distance are what the configuration reads back
    worse = out
    assert main(["spheres", "fit", "--urdf", str(tmp_path / "schunk_5dof.urdf"), *ARGS]) == 0
    out = json.loads(capsys.readouterr().out)
    assert out["exact"] and out["written"] is True and out["missed_on_fit_samples"] == 0
    assert (out["false_alarm_rate_with_exact_on_fit_samples"]
            < worse["false_alarm_rate_with_exact_on_fit_samples"])
    sc = load_config(tmp_path / "schunk_5dof.urdf", required=True).safety.self_collision
    assert {tuple(e["pair"]) for e in out["exact"]} == set(sc.exact)
    assert sc.exact_distance == out["exact_buffer_m"]
