"""Descriptive statistics and intervals (eq. 9.1-9.2) against direct formulas and scipy's
own interval routine, on data the thesis did not print."""

from __future__ import annotations

import math

import numpy as np
import pytest
from hypothesis import given
from hypothesis import strategies as st
from scipy import stats

from modelctl.errors import InputError
from modelctl.experiment.describe import interval, summarize, t_value


def _direct_interval(x, level):
    n = len(x)
    mean = sum(x) / n
    sd = math.sqrt(sum((v - mean) ** 2 for v in x) / (n - 1))
    lo, hi = stats.t.interval(level, n - 1, loc=mean, scale=sd / math.sqrt(n))
    return mean, sd, lo, hi


@pytest.mark.parametrize("seed, n, level", [(1, 5, 0.9), (2, 12, 0.95), (3, 30, 0.99),
                                             (4, 2, 0.8), (5, 10, 0.9)])
def test_interval_matches_scipy_on_generated_data(seed, n, level):
    x = np.random.default_rng(seed).lognormal(4.5, 0.6, size=n)
    mean, sd, lo, hi = _direct_interval(x.tolist(), level)
    s = summarize(x, level)
    assert s.n == n and s.mean == pytest.approx(mean, rel=1e-13)
    assert s.sd == pytest.approx(sd, rel=1e-12)
    assert s.sem == pytest.approx(sd / math.sqrt(n), rel=1e-12)
    assert s.interval.lower == pytest.approx(lo, rel=1e-12)
    assert s.interval.upper == pytest.approx(hi, rel=1e-12)
    assert s.interval.df == n - 1 and s.interval.coverage == pytest.approx(level)


def test_thesis_convention_is_the_one_sided_quantile_rounded():
    assert t_value(0.9, 9, "thesis") == 1.38
    assert t_value(0.95, 9, "thesis") == 1.83          # t_{0.95, 9} = 1.8331
    assert t_value(0.9, 9) == pytest.approx(1.833113, abs=1e-6)
    ci = interval(np.arange(10.0), 0.9, "thesis")
    assert ci.t == 1.38 and ci.coverage == pytest.approx(0.799, abs=5e-4)


@given(st.lists(st.floats(-1e4, 1e4, allow_nan=False), min_size=2, max_size=40)
       .filter(lambda v: np.std(v) > 1e-6),
       st.sampled_from([0.5, 0.8, 0.9, 0.95, 0.99]))
def test_interval_invariants(values, level):
    x = np.array(values)
    proper = interval(x, level)
    thesis = interval(x, level, "thesis")
    mid = float(np.mean(x))
    for ci in (proper, thesis):
        assert ci.lower <= mid <= ci.upper
        assert math.isclose(mid - ci.lower, ci.upper - mid, rel_tol=1e-9, abs_tol=1e-9)
    # the thesis's one-sided t is always below the two-sided one: a narrower interval
    assert thesis.t < proper.t
    lo, hi = stats.t.interval(level, x.size - 1, loc=mid,
                              scale=np.std(x, ddof=1) / math.sqrt(x.size))
    assert math.isclose(proper.lower, lo, rel_tol=1e-9, abs_tol=1e-9)
    assert math.isclose(proper.upper, hi, rel_tol=1e-9, abs_tol=1e-9)


def test_mode_lists_every_most_frequent_value_and_none_when_nothing_repeats():
    assert summarize(np.array([2, 3, 3, 2, 5.0]), 0.9).mode == (2.0, 3.0)
    assert summarize(np.array([2, 3, 3, 1.0]), 0.9).mode == (3.0,)
    s = summarize(np.array([1.5, 2.5, 4.0]), 0.9)
    assert s.mode == () and s.mode_count == 1


def test_missing_values_are_left_out_and_one_value_has_no_interval():
    s = summarize(np.array([4.0, np.nan, 6.0]), 0.9)
    assert s.n == 2 and s.mean == 5.0
    one = summarize(np.array([4.0, np.nan]), 0.9)
    assert one.n == 1 and one.sd is None and one.interval is None


@pytest.mark.parametrize("level", [0.4, 1.0, float("nan"), 90])
def test_bad_level_is_refused(level):
    with pytest.raises(InputError, match="confidence level"):
        interval(np.arange(5.0), level)


def test_unknown_convention_is_refused():
    with pytest.raises(InputError, match="unknown convention"):
        t_value(0.9, 9, "one-sided")
