"""``modelctl teleop --study FILE --participant ID``: one trial appended per session; bad
input refused with one line before anything moves; a halted session records nothing."""

from __future__ import annotations

import dataclasses

import pytest

import modelctl.cli.teleop as teleop_cli
from modelctl.cli import main
from modelctl.experiment.study import load_study

SHORT = ["--duration", "1.5", "--no-log", "--quiet"]


def _teleop(study, participant, *extra):
    return main(["teleop", "--study", str(study), "--participant", participant, *SHORT,
                 *extra])


def test_two_sessions_are_the_participants_trials_1_and_2(tmp_path, capsys):
    study = tmp_path / "study.csv"
    assert _teleop(study, "P1", "--strategy", "ppc") == 0
    assert "recorded trial 1 of participant P1 (ppc)" in capsys.readouterr().out
    assert _teleop(study, "P1", "--strategy", "bpsc", "--seed", "4") == 0
    assert _teleop(study, "P2", "--strategy", "bpsc") == 0      # a new participant is fine
    trials = load_study(study)
    assert [(t.participant, t.strategy, t.order) for t in trials] == [
        ("P1", "ppc", 1), ("P1", "bpsc", 2), ("P2", "bpsc", 1)]
    t = trials[1]
    assert t.seed == 4 and t.score is None and t.wires_cut == 0
    assert t.stations_forfeited == 3 and t.time_s >= 1.5
    assert t.notes == "end=duration; time cap reached; master=scripted"
    # modelctl stats summarises the recorded study
    assert main(["stats", str(study)]) == 0
    assert "Time quantities" in capsys.readouterr().out


def _one_line_error(capsys, *needles):
    err = capsys.readouterr().err.strip()
    assert err.count("\n") == 0, err
    for n in needles:
        assert n in err, err


def test_a_duplicate_trial_is_refused_before_the_session(tmp_path, capsys, monkeypatch):
    study = tmp_path / "study.csv"
    assert _teleop(study, "P1") == 0
    before = study.read_bytes()
    capsys.readouterr()

    def no_session(opts):
        raise AssertionError("the session must not be built")

    monkeypatch.setattr(teleop_cli, "build_session", no_session)
    assert _teleop(study, "P1") == 2
    _one_line_error(capsys, "duplicate trial", "'P1'", "'ppc'")
    assert study.read_bytes() == before


@pytest.mark.parametrize("args, needles", [
    (["--study", "{dir}/s.csv"], ["--study needs --participant"]),
    (["--participant", "P1"], ["--participant needs --study"]),
    (["--study", "{dir}/s.csv", "--participant", "bad id"], ["participant 'bad id'"]),
    (["--study", "{dir}/none/s.csv", "--participant", "P1"], ["does not exist"]),
])
def test_bad_arguments_are_one_line(tmp_path, capsys, args, needles):
    args = [a.replace("{dir}", str(tmp_path)) for a in args]
    assert main(["teleop", *args, *SHORT]) == 2
    _one_line_error(capsys, *needles)
    assert not (tmp_path / "s.csv").exists()


def test_a_damaged_file_is_refused_and_left_as_it_was(tmp_path, capsys):
    study = tmp_path / "study.csv"
    damaged = "participant,strategy,order\nP1,ppc\n"
    study.write_text(damaged)
    assert _teleop(study, "P2") == 2
    _one_line_error(capsys, "line 1: not a study file header")
    assert study.read_text() == damaged


def test_a_halted_session_records_nothing(tmp_path, capsys, monkeypatch):
    study = tmp_path / "study.csv"
    real = teleop_cli.build_session

    def faulty(opts):
        def fault(sim):
            next(iter(sim.modules.values())).inject_fault()
        return real(dataclasses.replace(opts, on_sim=fault))

    monkeypatch.setattr(teleop_cli, "build_session", faulty)
    assert _teleop(study, "P1") == 1
    err = capsys.readouterr().err
    assert "halted" in err and "not recorded" in err
    assert not study.exists()
