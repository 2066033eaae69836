"""The journal of a simulated study: records read back exactly, a torn last line (a kill
while it was written) dropped and its trial run again, damage and other studies refused,
one study at a time."""

from __future__ import annotations

import json

import pytest

from modelctl.experiment.journal import Journal, JournalError, journal_path
from modelctl.experiment.runner import run_trials


def _journal(path, study, results):
    with Journal.open(path, study.identity, study.specs) as journal:
        for r in results:
            journal.record(r)
    return path.read_bytes()


def test_the_journal_sits_beside_the_study_file(tmp_path):
    assert journal_path(tmp_path / "s.csv") == tmp_path / "s.csv.journal.jsonl"


def test_records_read_back_as_the_results_that_were_written(tmp_path, study):
    path = tmp_path / "j.jsonl"
    text = _journal(path, study, study.results[::-1])
    lines = text.decode().splitlines()
    assert json.loads(lines[0])["study"] == json.loads(json.dumps(study.identity))
    assert [json.loads(line)["key"] for line in lines[1:]] == [
        list(r.key) for r in study.results[::-1]]
    with Journal.open(path, study.identity, study.specs) as journal:
        assert not journal.torn and journal.kept_at_start == len(study.results)
        for r in study.results:
            back = journal.results[r.key]
            assert back.spec is study.specs[study.specs.index(r.spec)]
            assert (back.trial, back.halt, back.runs, back.end, back.wall_s) == (
                r.trial, r.halt, r.runs, r.end, r.wall_s)
            assert json.dumps(back.extra) == json.dumps(r.extra)
    assert path.read_bytes() == text                       # reading changes nothing


def test_a_torn_last_record_is_dropped_cut_off_and_its_trial_run_again(tmp_path, study):
    path = tmp_path / "t.jsonl"
    whole = _journal(path, study, study.results[:3])
    last = whole.splitlines(keepends=True)[-1]
    path.write_bytes(whole[: len(whole) - len(last) // 2])   # killed mid-write
    with Journal.open(path, study.identity, study.specs) as journal:
        assert journal.torn
        assert set(journal.results) == {r.key for r in study.results[:2]}
        assert path.read_bytes() == whole[: len(whole) - len(last)]
        ran = []
        results = run_trials(study.specs, on_result=ran.append, journal=journal)
    assert [r.key for r in ran] == [r.key for r in study.results[2:]]
    assert study.write(results, tmp_path / "t.csv") == study.study_file
    assert path.read_bytes().count(b"\n") == 1 + len(study.results)


@pytest.mark.parametrize("tail", [b"\x00" * 40, b'{"key":[0,1,', b'{"key":[0,1,\n', b"[]\n"],
                         ids=["zeros", "cut", "cut-newline", "not-a-record"])
def test_a_garbled_end_is_a_torn_record(tmp_path, study, tail):
    path = tmp_path / "g.jsonl"
    good = _journal(path, study, study.results[:1])
    path.write_bytes(good + tail)
    with Journal.open(path, study.identity, study.specs) as journal:
        assert journal.torn and set(journal.results) == {study.results[0].key}
    assert path.read_bytes() == good


def test_damage_before_the_end_is_refused_with_one_line(tmp_path, study):
    path = tmp_path / "d.jsonl"
    lines = _journal(path, study, study.results[:2]).splitlines(keepends=True)
    record = json.loads(lines[1])
    record["result"]["trial"]["wires_cut"] = -1                 # not a valid trial
    damaged = lines[0] + json.dumps(record).encode() + b"\n" + lines[2]
    path.write_bytes(damaged)
    with pytest.raises(JournalError) as err:
        Journal.open(path, study.identity, study.specs)
    text = str(err.value)
    assert "line 2 is damaged" in text and "--fresh" in text and "\n" not in text
    assert path.read_bytes() == damaged


def test_a_foreign_file_is_refused(tmp_path, study):
    path = tmp_path / "f.jsonl"
    path.write_text("participant,strategy\nP01,ppc\n")
    with pytest.raises(JournalError, match="not a journal of modelctl experiment"):
        Journal.open(path, study.identity, study.specs)


def test_another_study_is_refused_and_fresh_discards_the_trials(tmp_path, study):
    path = tmp_path / "o.jsonl"
    before = _journal(path, study, study.results[:2])
    other = dict(study.identity, seed=study.seed + 1, specs="0" * 64)
    with pytest.raises(JournalError) as err:
        Journal.open(path, other, study.specs)
    text = str(err.value)
    assert f"--seed {study.seed} there, {study.seed + 1} here" in text
    assert "discard its 2 finished trials" in text and "\n" not in text
    assert path.read_bytes() == before
    with Journal.open(path, other, study.specs, fresh=True) as journal:
        assert journal.results == {} and journal.discarded == 2
    assert json.loads(path.read_text())["study"]["seed"] == study.seed + 1


def test_an_empty_or_torn_header_holds_no_trial(tmp_path, study):
    path = tmp_path / "h.jsonl"
    path.write_bytes(b'{"journal":"modelctl exp')              # killed writing the header
    with Journal.open(path, study.identity, study.specs) as journal:
        assert journal.results == {}
    assert path.read_bytes().count(b"\n") == 1


def test_one_study_at_a_time(tmp_path, study):
    path = tmp_path / "l.jsonl"
    with Journal.open(path, study.identity, study.specs), \
            pytest.raises(JournalError, match="in use"):
        Journal.open(path, study.identity, study.specs)
    with Journal.open(path, study.identity, study.specs) as journal:   # released
        journal.remove()
    assert not path.exists()
