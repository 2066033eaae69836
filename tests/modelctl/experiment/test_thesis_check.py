"""`modelctl stats` on the shipped Table 9.1: every printed number of Tables 9.2-9.5 is
reproduced or flagged as a thesis error with its reason (docs/thesis-errata.md E8-E12)."""

from __future__ import annotations

import math

import numpy as np
import pytest
from scipy import stats

from modelctl.experiment import thesis
from modelctl.experiment.table import thesis_table

#: Table 9.1 as printed in the thesis text (participant, PPC time, BPSC time, PPC score,
#: BPSC score), typed from the text independently of the shipped CSV.
TABLE_9_1 = [
    (1, 83.5, 115.5, 2, 1), (2, 97.0, 64.5, 3, 4), (3, 76.5, 92.75, 4, 2),
    (4, 173.5, 73.0, 2, 3), (5, 107.5, 125.25, 3, 2), (6, 90.5, 230.0, 5, 3),
    (7, 65.0, 77.75, 3, 5), (8, 81.5, 43.75, 2, 3), (9, 196.0, 394.5, 3, 2),
    (10, 103.75, 447.25, 4, 2),
]


@pytest.fixture(scope="module")
def table():
    return thesis_table()


@pytest.fixture(scope="module")
def cells(table):
    return {c.printed.key: c for c in thesis.check_tables(table)}


def test_shipped_csv_is_table_9_1_of_the_text(table):
    assert table.participants == tuple(str(r[0]) for r in TABLE_9_1)
    assert table.strategies == ("ppc", "bpsc")
    for j, (m, s) in enumerate([("time_s", "ppc"), ("time_s", "bpsc"), ("score", "ppc"),
                                ("score", "bpsc")], start=1):
        assert table.column(m, s).tolist() == [float(r[j]) for r in TABLE_9_1]


def test_every_printed_number_is_checked(cells):
    assert len(cells) == 18
    assert {c.printed.table for c in cells.values()} == {"9.2", "9.3", "9.4", "9.5"}


def _direct(values):
    """Mean and sample sd by the textbook sums, independent of numpy's std."""
    n = len(values)
    mean = sum(values) / n
    return mean, math.sqrt(sum((v - mean) ** 2 for v in values) / (n - 1))


@pytest.mark.parametrize("key, column", [
    ("9.2:mean:time_s:ppc", 1), ("9.2:mean:time_s:bpsc", 2), ("9.3:mean:score:ppc", 3),
    ("9.3:mean:score:bpsc", 4), ("9.2:sd:time_s:ppc", 1), ("9.2:sd:time_s:bpsc", 2),
    ("9.3:sd:score:ppc", 3),
])
def test_means_and_sds_are_reproduced_to_the_printed_precision(cells, key, column):
    mean, sd = _direct([r[column] for r in TABLE_9_1])
    cell = cells[key]
    expected = mean if ":mean:" in key else sd
    assert cell.matches and cell.reason is None
    assert cell.computed == pytest.approx(expected, abs=1e-12)
    assert round(expected, cell.printed.decimals) == pytest.approx(cell.printed.value)


def test_modes_are_reproduced(cells):
    assert cells["9.3:mode:score:ppc"].matches and cells["9.3:mode:score:ppc"].computed == 3
    assert cells["9.3:mode:score:bpsc"].matches and cells["9.3:mode:score:bpsc"].computed == 2


def test_bpsc_score_sd_is_misprinted_with_a_digit_missing(cells):
    cell = cells["9.3:sd:score:bpsc"]
    _, sd = _direct([r[4] for r in TABLE_9_1])
    assert not cell.matches
    assert f"{sd:.4f}" == "1.1595" and cell.printed.text == "1.595"
    assert "digit missing (1.1595 → 1.595)" in cell.reason
    assert "built with the data's value" in cell.reason


def test_intervals_are_not_90_percent_but_the_thesis_convention_reproduces_them(cells):
    bounds = [c for c in cells.values() if c.printed.quantity.startswith("ci_")]
    assert len(bounds) == 8
    for c in bounds:
        assert not c.matches
        assert "not a two-sided 90% bound" in c.reason and "t = 1.38" in c.reason
        assert c.matches_thesis_convention, c.printed.key
        # the thesis convention, recomputed here directly: x̄ ± 1.38 s/√n
        col = {("time_s", "ppc"): 1, ("time_s", "bpsc"): 2, ("score", "ppc"): 3,
               ("score", "bpsc"): 4}[(c.printed.measure, c.printed.strategy)]
        mean, sd = _direct([r[col] for r in TABLE_9_1])
        sign = -1 if c.printed.quantity == "ci_lower" else 1
        assert round(mean + sign * 1.38 * sd / math.sqrt(10), 2) == pytest.approx(
            c.printed.value)
        proper = mean + sign * stats.t.ppf(0.95, 9) * sd / math.sqrt(10)
        assert c.computed == pytest.approx(proper, rel=1e-12)


def test_the_t_of_the_thesis_is_1_38_a_two_sided_80_percent_value(table):
    t = thesis.implied_t(table)
    assert 1.3798 < t.lower <= 1.38 <= t.upper < 1.3801
    assert t.thesis_t == 1.38
    assert t.one_sided_t == pytest.approx(1.383029, abs=1e-6)     # the printed table's 1.383
    assert not t.lower <= t.one_sided_t <= t.upper                 # 1.383 misses the times
    assert t.two_sided_t == pytest.approx(1.833113, abs=1e-6)
    assert t.coverage[0] == pytest.approx(0.799, abs=5e-4)
    # 1.383 itself would give 88.68 < μ < 126.27, not the printed 88.72 < μ < 126.23
    mean, sd = _direct([r[1] for r in TABLE_9_1])
    assert round(mean - 1.383 * sd / math.sqrt(10), 2) == 88.68


def test_claims_of_section_9_2(table):
    status = {c["id"]: c["status"] for c in thesis.check_claims(table)}
    assert status == {
        "scores_mean": "unsupported", "bpsc_higher_score": "holds",
        "bpsc_higher_and_faster": "holds", "modes": "holds", "high_end_scores": "holds",
        "ppc_higher_score": "holds", "order_effect": "unsupported",
        "ppc_score_interval": "fails", "bpsc_score_interval": "fails",
        "time_mean": "unsupported", "ppc_slower": "holds", "last_participant": "fails",
        "ppc_outlier": "unverifiable", "bpsc_outlier": "holds", "bpsc_time_interval": "fails",
    }
    assert set(status.values()) <= set(thesis.STATUSES)


def test_claim_counts_independently(table):
    """The counts the text quotes, recounted from the typed Table 9.1."""
    assert sum(r[4] > r[3] for r in TABLE_9_1) == 4              # BPSC scored higher
    assert sum(r[3] > r[4] for r in TABLE_9_1) == 6              # PPC scored higher
    assert sum(r[1] > r[2] for r in TABLE_9_1) == 3              # PPC took longer
    faster = [r[0] for r in TABLE_9_1 if r[4] > r[3] and r[2] < r[1]]
    assert faster == [2, 4, 8]
    assert divmod(447.25, 60) == (7, 27.25)                      # not 7 min 47 s
    observed = {c["id"]: c["observed"] for c in thesis.check_claims(table)}
    assert "7 min 27.25 s" in observed["last_participant"]
    assert "participants 2, 4, 8" in observed["bpsc_higher_and_faster"]


def test_the_printed_ranges_would_not_hold_90_percent_of_new_means(table):
    """The §9.2 reading "90 % of the new cases would fall in the range", by simulation: draw
    a study of 10, build the thesis's interval (x̄ ± 1.38 s/√10), draw a new study of 10 and
    count how often its mean falls inside. The report's figure (about 65 %) must agree."""
    rng = np.random.default_rng(2012)
    first = rng.normal(0.0, 1.0, size=(40_000, 10))
    again = rng.normal(0.0, 1.0, size=(40_000, 10)).mean(axis=1)
    mean, sd = first.mean(axis=1), first.std(axis=1, ddof=1)
    half = 1.38 * sd / math.sqrt(10)
    inside = float(np.mean(np.abs(again - mean) < half))
    assert inside == pytest.approx(0.645, abs=0.01)
    observed = {c["id"]: c["observed"] for c in thesis.check_claims(table)}
    for key in ("bpsc_score_interval", "bpsc_time_interval"):
        assert "about 65% of them, not 90 %" in observed[key]


def test_the_printed_intervals_cover_the_mean_80_not_90_percent():
    """Coverage of x̄ ± t s/√n over simulated studies of 10: t = 1.38 covers about 80 %,
    the two-sided t_{0.95, 9} covers 90 % (independent of the code under test)."""
    rng = np.random.default_rng(7)
    x = rng.normal(5.0, 2.0, size=(40_000, 10))
    mean, sem = x.mean(axis=1), x.std(axis=1, ddof=1) / math.sqrt(10)
    for t, expected in ((1.38, 0.80), (stats.t.ppf(0.95, 9), 0.90)):
        assert float(np.mean(np.abs(mean - 5.0) < t * sem)) == pytest.approx(expected, abs=0.01)
