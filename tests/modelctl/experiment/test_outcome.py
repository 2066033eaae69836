"""A session summary becomes a study-file trial; a halted session does not."""

from __future__ import annotations

import pytest

from modelctl.experiment.outcome import (
    FinishWatch,
    HaltedTrialError,
    safety_interventions,
    trial_from_summary,
)


def _summary(**kw):
    s = {"duration_s": 71.3, "wires_cut": 2, "wrong_wires_cut": 1, "stations_lost": 1,
         "stations": {"a": {}, "b": {}, "c": {}}, "end": "task_finished", "halt": None,
         "status_counts": {"accepted": 500, "projected": 7, "rejected_table": 3,
                           "held_infeasible": 2, "released": 40}}
    s.update(kw)
    return s


def test_fields_of_a_finished_trial():
    t = trial_from_summary(_summary(), participant="P1", strategy="ppc", order=2,
                           finished_at=70.2, seed=5)
    assert (t.participant, t.strategy, t.order, t.seed) == ("P1", "ppc", 2, 5)
    assert t.time_s == 70.2                    # when the task was done, not the settle time
    assert (t.wires_cut, t.wrong_wires, t.stations_forfeited) == (2, 1, 1)
    assert t.safety_interventions == 7 + 3 + 2  # projected, rejected, held; not released
    assert t.score is None and t.notes == "end=task_finished"


def test_a_capped_trial_records_the_time_it_ran_and_says_so():
    t = trial_from_summary(_summary(end="duration", wires_cut=0, duration_s=5.0),
                           participant="P1", strategy="bpsc", order=1, finished_at=None,
                           notes="simulated")
    assert t.time_s == 5.0 and t.stations_forfeited == 3
    assert t.notes == "end=duration; time cap reached; simulated"


def test_a_halted_session_is_refused():
    with pytest.raises(HaltedTrialError, match=r"driver: module 3 faulted.*not recorded"):
        trial_from_summary(_summary(halt={"cause": "driver", "message": "module 3 faulted"}),
                           participant="P1", strategy="ppc", order=1, finished_at=None)


def test_interventions_count():
    assert safety_interventions({"accepted": 3, "released": 4}) == 0
    assert safety_interventions({"rejected_limit": 1, "held_bad_input": 2}) == 3


class _Loop:
    def __init__(self):
        self.t = 0.0
        self.p = type("P", (), {})()
        self.p.task = type("T", (), {"finished": False})()
        self.p.master = object()


def test_finish_watch_keeps_the_first_finished_cycle():
    loop, w = _Loop(), FinishWatch()
    for k in range(5):
        loop.t = k * 0.01
        loop.p.task.finished = k >= 3
        w(loop)
    assert w.finished_at == pytest.approx(0.03)
