"""The study file: round trip, refusals with one-line errors, and atomic rewrites."""

from __future__ import annotations

import os

import pytest
from hypothesis import given
from hypothesis import strategies as st

from modelctl.experiment import atomic, study
from modelctl.experiment.study import (
    STUDY_COLUMNS,
    StudyError,
    Trial,
    append_trial,
    load_study,
    parse_study,
    render,
    set_score,
)


def _trial(participant="P1", strategy="ppc", order=1, **kw):
    base = dict(time_s=83.5, wires_cut=3, wrong_wires=0, stations_forfeited=0,
                safety_interventions=2)
    return Trial(participant, strategy, order, **{**base, **kw})


def _one_line(exc_info):
    message = str(exc_info.value)
    assert "\n" not in message and message
    return message


def test_round_trip_through_the_file(tmp_path):
    path = tmp_path / "study.csv"
    trials = [_trial(), _trial(strategy="bpsc", order=2, time_s=115.25, score=4, seed=12,
                               notes='knocked station 2 over, said "hard"'),
              _trial("P2", "bpsc", 1, time_s=64.5, wires_cut=2, stations_forfeited=1)]
    for t in trials:
        append_trial(path, t)
    assert load_study(path) == trials
    assert path.read_text().splitlines()[0] == ",".join(STUDY_COLUMNS)
    assert not [p for p in tmp_path.iterdir() if p.name != "study.csv"]   # no temp left


names = st.from_regex(r"[A-Za-z0-9][A-Za-z0-9_.-]{0,8}", fullmatch=True)


@given(st.lists(st.tuples(names, st.floats(0.01, 1e4), st.integers(0, 9),
                          st.one_of(st.none(), st.integers(1, 5)),
                          st.text(st.characters(blacklist_characters="\r\n",
                                                blacklist_categories=("Cs",)), max_size=20)),
                min_size=1, max_size=6, unique_by=lambda t: t[0]))
def test_render_and_parse_are_inverse(rows):
    trials = [Trial(p, "ppc", 1, t, w, 0, 0, 1, score=s, notes=n.strip())
              for p, t, w, s, n in rows]
    assert parse_study(render(trials), "x.csv") == trials


def test_set_score_writes_only_that_score(tmp_path):
    path = tmp_path / "s.csv"
    append_trial(path, _trial())
    append_trial(path, _trial(strategy="bpsc", order=2))
    assert set_score(path, "P1", "bpsc", 2) is None
    trials = load_study(path)
    assert [t.score for t in trials] == [None, 2]
    with pytest.raises(StudyError, match="already scored 'bpsc' 2; pass --replace"):
        set_score(path, "P1", "bpsc", 3)
    assert set_score(path, "P1", "bpsc", 3, replace_score=True) == 2
    assert load_study(path)[1].score == 3


@pytest.mark.parametrize("call, fragment", [
    (lambda p: append_trial(p, _trial()), "duplicate trial: participant 'P1' already has"),
    (lambda p: append_trial(p, _trial(strategy="bpsc")), "already has a trial with order 1"),
    (lambda p: set_score(p, "P9", "ppc", 3), "participant 'P9' is not in"),
    (lambda p: set_score(p, "P1", "hybrid", 3), "has no 'hybrid' trial"),
    (lambda p: set_score(p, "P1", "ppc", 6), "not on the ease-of-use scale"),
    (lambda p: set_score(p, "P1", "ppc", 0), "not on the ease-of-use scale"),
    (lambda p: set_score(p, "P1", "ppc", 2.5), "not on the ease-of-use scale"),
    (lambda p: set_score(p, "P1", "ppc", True), "not on the ease-of-use scale"),
])
def test_bad_input_is_refused_and_the_file_is_unchanged(tmp_path, call, fragment):
    path = tmp_path / "s.csv"
    append_trial(path, _trial())
    before = path.read_bytes()
    with pytest.raises(StudyError) as exc:
        call(path)
    assert fragment in _one_line(exc)
    assert path.read_bytes() == before


@pytest.mark.parametrize("kw, fragment", [
    ({"time_s": float("nan")}, "time_s"), ({"time_s": 0.0}, "time_s"),
    ({"wires_cut": -1}, "wires_cut"), ({"order": 0}, "order"), ({"score": 7}, "score 7"),
    ({"notes": "two\nlines"}, "one line"), ({"participant": "a b"}, "participant"),
    ({"strategy": ""}, "strategy"),
])
def test_a_bad_trial_is_refused(kw, fragment):
    with pytest.raises(StudyError) as exc:
        _trial(**kw)
    assert fragment in _one_line(exc)


@pytest.mark.parametrize("text, fragment", [
    ("", "is empty"),
    ("participant,strategy\nP1,ppc\n", "line 1: not a study file header"),
    (",".join(STUDY_COLUMNS) + "\nP1,ppc,1,83.5,3,0\n", "line 2: 6 fields instead of 11"),
    (",".join(STUDY_COLUMNS) + "\nP1,ppc,1,fast,3,0,0,0,,,\n", "line 2: time_s 'fast'"),
    (",".join(STUDY_COLUMNS) + "\nP1,ppc,1,83.5,3,0,0,0,9,,\n", "line 2: score 9"),
    (",".join(STUDY_COLUMNS) + "\nP1,ppc,1,83.5,3,0,0,0,,,\nP1,ppc,2,90,3,0,0,0,,,\n",
     "line 3: duplicate trial"),
])
def test_a_damaged_file_is_refused_naming_the_line(tmp_path, text, fragment):
    path = tmp_path / "s.csv"
    path.write_text(text)
    with pytest.raises(StudyError) as exc:
        load_study(path)
    assert fragment in _one_line(exc)
    with pytest.raises(StudyError):          # and nothing is appended to a damaged file
        append_trial(path, _trial("P7"))
    assert path.read_text() == text


def test_missing_file_and_missing_folder(tmp_path):
    with pytest.raises(StudyError, match="does not exist"):
        load_study(tmp_path / "none.csv")
    with pytest.raises(StudyError, match="create it first"):
        append_trial(tmp_path / "no" / "s.csv", _trial())


@pytest.mark.parametrize("target", ["replace", "fsync", "write"])
def test_a_crash_mid_write_leaves_the_previous_file_intact(tmp_path, monkeypatch, target):
    path = tmp_path / "s.csv"
    append_trial(path, _trial())
    before = path.read_bytes()

    def boom(*args, **kwargs):
        raise OSError(28, "No space left on device")

    if target == "replace":
        monkeypatch.setattr(atomic.os, "replace", boom)
    elif target == "fsync":
        monkeypatch.setattr(atomic.os, "fsync", boom)
    else:
        real_fdopen = os.fdopen

        class Half:
            def __init__(self, fh):
                self.fh = fh

            def __enter__(self):
                return self

            def __exit__(self, *exc):
                self.fh.close()

            def write(self, data):             # half the bytes reach the disk, then a crash
                self.fh.write(data[: len(data) // 2])
                raise OSError(5, "Input/output error")

        monkeypatch.setattr(atomic.os, "fdopen", lambda fd, mode: Half(real_fdopen(fd, mode)))
    with pytest.raises(StudyError) as exc:
        append_trial(path, _trial(strategy="bpsc", order=2))
    assert "the file is unchanged" in _one_line(exc)
    with pytest.raises(StudyError):
        set_score(path, "P1", "ppc", 4)
    monkeypatch.undo()
    assert path.read_bytes() == before
    assert [p.name for p in tmp_path.iterdir()] == ["s.csv"]       # no temporary file left
    assert load_study(path) == [_trial()]


def test_the_file_keeps_its_permissions(tmp_path):
    path = tmp_path / "s.csv"
    append_trial(path, _trial())
    os.chmod(path, 0o640)
    set_score(path, "P1", "ppc", 5)
    assert path.stat().st_mode & 0o777 == 0o640
    assert study.load_study(path)[0].score == 5


def test_numpy_numbers_are_accepted_and_stored_as_python_numbers(tmp_path):
    import numpy as np

    t = Trial("P1", "ppc", np.int64(1), np.float64(83.5), np.int32(3), np.int64(0), 0, 2,
              score=np.int64(4))
    assert type(t.order) is int and type(t.wires_cut) is int and type(t.score) is int
    assert type(t.time_s) is float
    path = tmp_path / "s.csv"
    append_trial(path, t)
    assert load_study(path) == [t] == [_trial(score=4)]
