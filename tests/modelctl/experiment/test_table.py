"""The per-participant table from its two file formats."""

from __future__ import annotations

import numpy as np
import pytest

from modelctl.experiment.study import StudyError, Trial, append_trial
from modelctl.experiment.table import load_table, parse_table


def test_study_file_becomes_aligned_columns_with_gaps(tmp_path):
    path = tmp_path / "s.csv"
    for t in (Trial("A", "ppc", 1, 80.0, 3, 0, 0, 1, score=4),
              Trial("A", "bpsc", 2, 120.0, 2, 1, 1, 0),
              Trial("B", "bpsc", 1, 60.0, 3, 0, 0, 0, score=2),
              Trial("C", "ppc", 1, 90.0, 1, 0, 2, 3)):
        append_trial(path, t)
    table = load_table(path)
    assert table.format == "study"
    assert table.participants == ("A", "B", "C") and table.strategies == ("ppc", "bpsc")
    np.testing.assert_array_equal(table.column("time_s", "ppc"), [80.0, np.nan, 90.0])
    np.testing.assert_array_equal(table.column("time_s", "bpsc"), [120.0, 60.0, np.nan])
    np.testing.assert_array_equal(table.column("score", "bpsc"), [np.nan, 2.0, np.nan])
    np.testing.assert_array_equal(table.column("stations_forfeited", "ppc"), [0, np.nan, 2])
    assert table.orders == {"A": ("ppc", "bpsc"), "B": ("bpsc",), "C": ("ppc",)}


def test_unscored_study_has_no_score_column(tmp_path):
    path = tmp_path / "s.csv"
    append_trial(path, Trial("A", "ppc", 1, 80.0, 3, 0, 0, 1))
    assert "score" not in load_table(path).values


def test_wide_table_with_any_strategy_names():
    table = parse_table("participant,x_1_time_s,x_1_score,y_time_s,y_wires_cut\n"
                        "p,10,3,12,2\nq,11,,13,1\n", "w.csv")
    assert table.format == "wide" and table.strategies == ("x_1", "y")
    assert table.measures() == ("time_s", "score", "wires_cut")
    np.testing.assert_array_equal(table.column("score", "x_1"), [3.0, np.nan])
    assert np.isnan(table.column("score", "y")).all()


@pytest.mark.parametrize("text, fragment", [
    ("", "is empty"),
    ("id,ppc_time_s\n1,2\n", "first column must be 'participant'"),
    ("participant,ppc_speed\n1,2\n", "column 'ppc_speed' is not STRATEGY_MEASURE"),
    ("participant,ppc_score\n1,2\n", "has no ppc_time_s column"),
    ("participant,ppc_time_s,ppc_time_s\n1,2,3\n", "a column appears twice"),
    ("participant,ppc_time_s\n1,2,3\n", "line 2: 3 fields instead of 2"),
    ("participant,ppc_time_s\n1,2\n1,3\n", "appears twice"),
    ("participant,ppc_time_s\n1,-2\n", "out of range"),
    ("participant,ppc_time_s,ppc_score\n1,2,3.5\n", "out of range"),
    ("participant,ppc_time_s\n1,abc\n", "'abc' is not a number"),
    ("participant,ppc_time_s\n", "holds no participants"),
])
def test_bad_wide_tables_are_refused_with_one_line(text, fragment):
    with pytest.raises(StudyError) as exc:
        parse_table(text, "w.csv")
    assert fragment in str(exc.value) and "\n" not in str(exc.value)
