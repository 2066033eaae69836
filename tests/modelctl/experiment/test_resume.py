"""An interrupted simulated study resumes to the study file of an uninterrupted run, byte
for byte: after Ctrl-C in the middle (the runner, the command and its printed resume
command), and after a SIGKILL of ``modelctl experiment --workers 2`` in another process;
a journal of other arguments is refused. The study: the fixture ``study`` (conftest.py)."""

from __future__ import annotations

import json
import os
import shlex
import signal
import subprocess
import sys
import time

import pytest

from modelctl.cli import main
from modelctl.experiment import simulate
from modelctl.experiment.journal import Journal, journal_path
from modelctl.experiment.runner import run_trials


@pytest.fixture(autouse=True)
def _python_handles_ctrl_c():
    """Python's own Ctrl-C handler, installed again with the system (sigaction) for each
    test: these tests send themselves SIGINT, and an earlier test of the same worker
    process (a native library's threads) must not decide where it goes."""
    old = signal.signal(signal.SIGINT, signal.default_int_handler)
    yield
    signal.signal(signal.SIGINT, old)


class _StopAfter:
    """An ``on_result`` that raises KeyboardInterrupt (Ctrl-C) after ``n`` results."""

    def __init__(self, n: int) -> None:
        self.n = n
        self.seen: list = []

    def __call__(self, result) -> None:
        self.seen.append(result)
        if len(self.seen) == self.n:
            raise KeyboardInterrupt


def test_an_interrupted_study_resumes_to_the_same_study_file(tmp_path, study):
    path = tmp_path / "s.csv.journal.jsonl"
    with Journal.open(path, study.identity, study.specs) as journal, \
            pytest.raises(KeyboardInterrupt):
        run_trials(study.specs, on_result=_StopAfter(2), journal=journal)
    assert path.read_bytes().count(b"\n") == 3          # the header and the two trials
    with Journal.open(path, study.identity, study.specs) as journal:
        kept = dict(journal.results)
        ran: list = []
        results = run_trials(study.specs, on_result=ran.append, journal=journal)
        journal.remove()
    assert [r.key for r in study.results] == sorted([*kept, *(r.key for r in ran)])
    assert [kept[r.key].trial for r in study.results[:2]] == [
        r.trial for r in study.results[:2]]
    assert study.write(results, tmp_path / "s.csv") == study.study_file
    assert not path.exists()


def test_ctrl_c_during_a_trial_stops_it_without_a_result(study, monkeypatch):
    """The loop halts on Ctrl-C (cause "interrupted"); that is the user stopping the
    study, not a halted trial to run again or to record."""

    class CtrlC(simulate.FinishWatch):
        def __call__(self, loop) -> None:
            super().__call__(loop)
            if loop.t > 0.2:
                os.kill(os.getpid(), signal.SIGINT)

    monkeypatch.setattr(simulate, "FinishWatch", CtrlC)
    with pytest.raises(KeyboardInterrupt):
        simulate.run_trial(study.specs[0])


def test_ctrl_c_prints_the_command_that_resumes(tmp_path, study, capsys, monkeypatch):
    out = tmp_path / "i.csv"
    record = Journal.record

    def record_then_ctrl_c(self, result):
        record(self, result)
        os.kill(os.getpid(), signal.SIGINT)

    monkeypatch.setattr(Journal, "record", record_then_ctrl_c)
    assert main([*study.cli_args, "--out", str(out), "--quiet"]) == 130
    monkeypatch.undo()
    err = capsys.readouterr().err.strip().splitlines()
    head = (f"modelctl experiment: interrupted: 1 of {len(study.specs)} trials kept in "
            f"{journal_path(out)}; resume with: ")
    assert err[-1].startswith(head) and not out.exists()
    command = shlex.split(err[-1][len(head):])
    assert command[:2] == ["modelctl", "experiment"]
    assert main(command[1:]) == 0
    assert f"resuming: 1 of {len(study.specs)} trials" in capsys.readouterr().err
    assert out.read_bytes() == study.study_file and not journal_path(out).exists()


def _records(path):
    return [json.loads(line) for line in path.read_bytes().splitlines()[1:]]


def test_a_journal_of_other_arguments_is_refused_with_exit_2(tmp_path, study, capsys):
    out = tmp_path / "m.csv"
    with Journal.open(journal_path(out), study.identity, study.specs) as journal:
        journal.record(study.results[0])
    before = journal_path(out).read_bytes()
    args = [*study.cli_args, "--out", str(out)]
    args[args.index("--seed") + 1] = str(study.seed + 1)
    assert main(args) == 2
    err = capsys.readouterr().err.strip()
    assert err.count("\n") == 0 and f"--seed {study.seed} there, {study.seed + 1} here" in err
    assert "--fresh" in err
    assert journal_path(out).read_bytes() == before and not out.exists()


def test_outputs_written_before_the_journal_was_removed(tmp_path, study, capsys):
    """Killed between writing the study file and removing the journal: the same command
    only finishes; a study file beside an incomplete journal is someone else's: refused."""
    out = tmp_path / "w.csv"
    out.write_bytes(study.study_file)
    with Journal.open(journal_path(out), study.identity, study.specs) as journal:
        for r in study.results:
            journal.record(r)
    assert main([*study.cli_args, "--out", str(out), "--quiet"]) == 0
    assert out.read_bytes() == study.study_file and not journal_path(out).exists()
    capsys.readouterr()
    with Journal.open(journal_path(out), study.identity, study.specs) as journal:
        journal.record(study.results[0])
    assert main([*study.cli_args, "--out", str(out), "--quiet"]) == 2
    assert "exists" in capsys.readouterr().err


def test_a_killed_study_resumes_with_the_same_command(tmp_path, study):
    """SIGKILL of ``modelctl experiment --workers 2`` once a trial is kept: the journal
    holds whole records only, the worker processes end with it (else ``communicate``
    would wait for them), and the same command finishes the study."""
    out = tmp_path / "k.csv"
    journal = journal_path(out)
    args = [*study.cli_args, "--out", str(out), "--quiet"]
    child = subprocess.Popen([sys.executable, "-m", "modelctl", *args],
                             stdout=subprocess.DEVNULL, stderr=subprocess.PIPE, text=True)
    try:
        deadline = time.monotonic() + 120
        while child.poll() is None and time.monotonic() < deadline:
            if journal.exists() and journal.read_bytes().count(b"\n") >= 2:
                child.kill()
                break
            time.sleep(0.005)
        _, err = child.communicate(timeout=60)
    finally:
        if child.poll() is None:
            child.kill()
            child.wait()
    assert child.returncode == -signal.SIGKILL, err
    records = _records(journal)
    assert 1 <= len(records) < len(study.specs) and not out.exists()
    assert main(args) == 0
    assert out.read_bytes() == study.study_file and not journal.exists()
    assert os.listdir(tmp_path) == ["k.csv"]
