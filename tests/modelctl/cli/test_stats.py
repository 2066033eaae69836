"""``modelctl stats``, ``modelctl study score`` and ``modelctl plot`` at the terminal."""

from __future__ import annotations

import json
import subprocess
import sys

import pytest

from modelctl.cli import main
from modelctl.experiment.study import Trial, append_trial, load_study


@pytest.fixture
def study_file(tmp_path):
    path = tmp_path / "study.csv"
    for i, (t1, t2) in enumerate([(80.0, 120.0), (95.5, 60.0), (70.0, 140.0), (88.0, 99.0)]):
        pid = f"P{i + 1}"
        first, second = ("ppc", "bpsc") if i % 2 == 0 else ("bpsc", "ppc")
        times = {"ppc": t1, "bpsc": t2}
        append_trial(path, Trial(pid, first, 1, times[first], 3, 0, 0, 0))
        append_trial(path, Trial(pid, second, 2, times[second], 2, 0, 1, 2))
    return path


def test_default_is_the_thesis_with_its_mismatches_flagged(capsys):
    assert main(["stats"]) == 0
    out = capsys.readouterr().out
    assert "107.4750" in out and "166.4250" in out and "42.9739" in out and "144.0173" in out
    assert out.count("MISMATCH") == 9
    assert "printed 1.595, computed 1.1595" in out
    assert "82.56 < μ < 132.39" in out                       # the proper 90 % interval
    assert "t = 1.38, i.e. t_{0.9, 9} = 1.3830 (one-sided 90 %)" in out


def test_thesis_convention_prints_the_thesis_intervals(capsys):
    assert main(["stats", "--thesis", "--convention", "thesis"]) == 0
    out = capsys.readouterr().out
    for printed in ("88.72 < μ < 126.23", "2.67 < μ < 3.53", "103.58 < μ < 229.27",
                    "2.19 < μ < 3.21"):
        assert printed in out
    assert "two-sided 79.9% intervals, not 90.0%" in out


def test_json_keys(capsys):
    assert main(["stats", "--json"]) == 0
    rep = json.loads(capsys.readouterr().out)
    assert set(rep) == {"source", "format", "participants", "strategies", "measures", "level",
                        "convention", "alpha", "power_target", "descriptive", "paired",
                        "design", "notes", "thesis"}
    ppc_time = rep["descriptive"]["ppc"]["time_s"]
    assert set(ppc_time) == {"n", "mean", "sd", "sem", "median", "mode", "mode_count", "ci"}
    assert set(ppc_time["ci"]) == {"level", "convention", "t", "df", "lower", "upper",
                                   "coverage"}
    time = next(p for p in rep["paired"] if p["measure"] == "time_s")
    assert time["t_test_p"] == pytest.approx(0.19104, abs=1e-5)
    assert time["wilcoxon"]["p"] == pytest.approx(0.375)
    assert time["power"]["min_detectable_dz"] == pytest.approx(0.996, abs=1e-3)
    th = rep["thesis"]
    assert th["mismatches"] == 9 and th["thesis_convention_reproduces_intervals"] is True
    assert th["implied_t"]["consistent_with_thesis_t"] is True
    assert len(th["claims"]) == 15


def test_stats_of_a_study_file_without_scores(study_file, capsys):
    assert main(["stats", str(study_file), "--json"]) == 0
    rep = json.loads(capsys.readouterr().out)
    assert rep["format"] == "study" and rep["thesis"] is None
    assert "score" not in rep["measures"] and "wires_cut" in rep["measures"]
    assert any("no trial is scored yet" in n for n in rep["notes"])
    assert rep["design"] == {"orders": {"ppc,bpsc": 2, "bpsc,ppc": 2}, "counterbalanced": True}
    assert main(["stats", str(study_file)]) == 0
    assert "Wires cut quantities" in capsys.readouterr().out


def test_score_then_stats(study_file, capsys):
    assert main(["study", "score", str(study_file), "P1", "ppc", "4"]) == 0
    assert "participant P1 scored ppc 4" in capsys.readouterr().out
    assert load_study(study_file)[0].score == 4
    assert main(["stats", str(study_file), "--json"]) == 0
    rep = json.loads(capsys.readouterr().out)
    assert rep["descriptive"]["ppc"]["score"]["n"] == 1
    assert any("7 trial(s) have no score yet" in n for n in rep["notes"])


def test_plot_command(study_file, capsys):
    assert main(["plot", str(study_file)]) == 0
    assert study_file.with_suffix(".png").read_bytes()[:4] == b"\x89PNG"
    assert "wrote" in capsys.readouterr().out


@pytest.mark.parametrize("args, fragment", [
    (["study", "score", "{f}", "P1", "ppc", "6"], "not on the ease-of-use scale"),
    (["study", "score", "{f}", "P1", "ppc", "four"], "is not a whole number"),
    (["study", "score", "{f}", "P9", "ppc", "3"], "participant 'P9' is not in"),
    (["stats", "{f}", "--thesis"], "either FILE or --thesis"),
    (["stats", "{d}/none.csv"], "does not exist"),
    (["plot", "{d}/none.csv"], "does not exist"),
])
def test_bad_input_exits_2_with_one_line(study_file, capsys, args, fragment):
    before = study_file.read_bytes()
    args = [a.format(f=study_file, d=study_file.parent) for a in args]
    assert main(args) == 2
    err = capsys.readouterr().err
    assert fragment in err and err.count("\n") == 1
    assert study_file.read_bytes() == before


def test_bad_level_and_damaged_file_from_a_shell(study_file, tmp_path):
    damaged = tmp_path / "damaged.csv"
    damaged.write_text(study_file.read_text()[:-9])          # a torn last line
    for args, fragment in ((["stats", "--level", "95"], "not a confidence level"),
                           (["stats", str(damaged)], "line 9: 6 fields instead of 11")):
        res = subprocess.run([sys.executable, "-m", "modelctl", *args], capture_output=True,
                             text=True, timeout=120)
        assert res.returncode == 2 and res.stdout == ""
        assert fragment in res.stderr and res.stderr.count("\n") == 1, res.stderr


def test_same_order_for_everyone_is_reported_as_confounded(tmp_path, capsys):
    path = tmp_path / "s.csv"
    for pid, t in (("A", 50.0), ("B", 61.0), ("C", 55.0)):
        append_trial(path, Trial(pid, "ppc", 1, t, 3, 0, 0, 0))
        append_trial(path, Trial(pid, "bpsc", 2, t + 20.0, 3, 0, 0, 0))
    assert main(["stats", str(path), "--json"]) == 0
    rep = json.loads(capsys.readouterr().out)
    assert rep["design"] == {"orders": {"ppc,bpsc": 3}, "counterbalanced": False}
    assert any("order and strategy are confounded" in n for n in rep["notes"])
    time = next(p for p in rep["paired"] if p["measure"] == "time_s")
    assert time["differences"] == [-20.0, -20.0, -20.0]
    assert time["t"] is None and time["cohen_dz"] is None       # no spread: no t, no d_z
    assert time["wilcoxon"]["w_minus"] == 6.0


def test_a_single_trial_is_summarised_without_intervals(tmp_path, capsys):
    path = tmp_path / "s.csv"
    append_trial(path, Trial("A", "ppc", 1, 50.0, 3, 0, 0, 0))
    assert main(["stats", str(path), "--json"]) == 0
    rep = json.loads(capsys.readouterr().out)
    assert rep["descriptive"]["ppc"]["time_s"]["ci"] is None and rep["paired"] == []
    assert rep["design"]["counterbalanced"] is None
