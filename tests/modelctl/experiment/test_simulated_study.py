"""Simulated studies: reproducible for a seed with 1 and 2 worker processes and on Ray,
the study file round-trips, and the CLI writes and summarises it.

Tiny on purpose (a full trial takes 20-60 s of wall time here): 2 participants × 2
strategies with a 2.5 s cap of simulated time. The trials' study-file rows are then alike
(all capped), so reproducibility is also checked on each trial's fingerprint (every
summary figure that does not measure the wall clock: verdict counts, smallest margins …),
which differs between participants and strategies.
"""

from __future__ import annotations

import importlib.util
import math

import pytest

from modelctl.cli import main
from modelctl.experiment.grid import parse_grid
from modelctl.experiment.runner import run_trials
from modelctl.experiment.simulate import plan_study
from modelctl.experiment.simulated import collect, write_outputs
from modelctl.experiment.study import STUDY_COLUMNS, load_study, render

STRATEGIES = ("ppc", "bpsc")
CAP = 2.5
SEED = 3


def _study(tmp_path, name, **backend):
    points = parse_grid([], STRATEGIES)
    specs = plan_study(2, STRATEGIES, SEED, points, CAP)
    results = run_trials(specs, **backend)
    out = tmp_path / f"{name}.csv"
    write_outputs(collect(results, points, [out]), None, STRATEGIES)
    prints = {(r.spec.participant, r.spec.strategy): r.extra["summary"] for r in results}
    return out, results, prints


def _equal(a, b):
    """Equal, floats to within 1e-9: the bus monitor's smallest obstacle distance (coal, an
    iterative solver) was seen to differ by 1e-12 m between a fresh worker process and the
    test process after other tests had run distance queries in it; it is reported, never
    used for control, and the study files are identical byte for byte."""
    if isinstance(a, dict) and isinstance(b, dict):
        return a.keys() == b.keys() and all(_equal(a[k], b[k]) for k in a)
    if isinstance(a, float) and isinstance(b, float):
        return math.isclose(a, b, rel_tol=0.0, abs_tol=1e-9)
    return a == b


def _same(prints, expected):
    """Equal fingerprints; on failure, the figures that differ."""
    diff = {key: {k: (v, expected[key].get(k)) for k, v in p.items()
                  if not _equal(expected[key].get(k), v)}
            for key, p in prints.items()}
    assert prints.keys() == expected.keys()
    assert not any(diff.values()), diff


@pytest.fixture(scope="module")
def serial(tmp_path_factory):
    return _study(tmp_path_factory.mktemp("serial"), "one")


def test_the_study_is_counterbalanced_sorted_and_unscored(serial):
    out, _, prints = serial
    trials = load_study(out)
    assert [(t.participant, t.order, t.strategy) for t in trials] == [
        ("P01", 1, "ppc"), ("P01", 2, "bpsc"), ("P02", 1, "bpsc"), ("P02", 2, "ppc")]
    assert all(t.score is None for t in trials)              # no invented scores
    assert all(t.notes.startswith("end=duration; time cap reached") for t in trials)
    assert all(CAP <= t.time_s < CAP + 0.1 for t in trials)
    assert len({t.seed for t in trials}) == 4
    # the trials really differ: a test of reproducibility that could fail
    assert len({repr(sorted(p.items())) for p in prints.values()}) == 4


def test_the_study_file_round_trips(serial):
    out = serial[0]
    text = out.read_text()
    assert text.splitlines()[0] == ",".join(STUDY_COLUMNS)
    assert render(load_study(out)) == text


def test_two_worker_processes_give_the_same_study(serial, tmp_path):
    out, _, prints = _study(tmp_path, "two", workers=2)
    assert out.read_bytes() == serial[0].read_bytes()
    _same(prints, serial[2])


@pytest.mark.skipif(importlib.util.find_spec("ray") is None,
                    reason="Ray is not installed (optional extra: pip install -e '.[ray]')")
def test_ray_started_locally_gives_the_same_study(serial, tmp_path):
    out, _, prints = _study(tmp_path, "ray", ray="local", workers=2)
    assert out.read_bytes() == serial[0].read_bytes()
    _same(prints, serial[2])


def test_cli_grid_writes_a_study_per_point_and_an_index(tmp_path, capsys):
    out = tmp_path / "sweep.csv"
    code = main(["experiment", "--participants", "1", "--strategies", "bpsc", "--duration",
                 "1", "--grid", "bpsc.max_speed=0.2,0.315", "--out", str(out), "--quiet"])
    assert code == 0
    captured = capsys.readouterr()
    g1, g2, index = (tmp_path / n for n in ("sweep-g1.csv", "sweep-g2.csv", "sweep-grid.csv"))
    assert g1.is_file() and g2.is_file() and index.is_file() and not out.exists()
    rows = index.read_text().splitlines()
    assert rows[0].startswith("point,settings,study_file,strategy,trials,time_s_mean")
    assert rows[1].startswith("1,bpsc.max_speed=0.2,sweep-g1.csv,bpsc,1,")
    assert rows[2].startswith("2,bpsc.max_speed=0.315,sweep-g2.csv,bpsc,1,")
    # the same participant and seed at every point (common random numbers)
    assert load_study(g1)[0].seed == load_study(g2)[0].seed
    assert "bpsc.max_speed=0.2" in captured.out and "wrote" in captured.out


def test_cli_summarises_with_the_statistics_and_refuses_to_overwrite(tmp_path, capsys):
    out = tmp_path / "s.csv"
    args = ["experiment", "--participants", "2", "--strategies", "ppc", "--duration", "0.5",
            "--out", str(out)]
    assert main(args) == 0
    captured = capsys.readouterr()
    assert "Time quantities (s)" in captured.out          # the modelctl stats report
    assert "2/2 trials" in captured.err and "ETA" in captured.err   # the progress bar
    before = out.read_bytes()
    assert main(args) == 2
    err = capsys.readouterr().err.strip()
    assert err.count("\n") == 0 and "exists" in err
    assert out.read_bytes() == before


@pytest.mark.parametrize("extra, message", [
    (["--strategies", "ppc,ppc"], "repeated"),
    (["--duration", "0"], "positive"),
    (["--grid", "warp=9"], "unknown key"),
    (["--strategies", "nosuch"], "unknown strategy"),
])
def test_cli_bad_input_is_one_line_before_anything_runs(tmp_path, capsys, extra, message):
    out = tmp_path / "x.csv"
    assert main(["experiment", "--participants", "1", "--out", str(out), *extra]) == 2
    err = capsys.readouterr().err.strip()
    assert message in err and err.count("\n") == 0
    assert not out.exists()
