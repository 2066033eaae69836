"""What n pairs can detect, checked by simulation and by binomial sums."""

from __future__ import annotations

import math

import numpy as np
import pytest
from scipy import stats

from modelctl.experiment import power


def _simulated_power(dz, n, trials=20_000, seed=3):
    rng = np.random.default_rng(seed)
    d = rng.normal(dz, 1.0, size=(trials, n))
    t = d.mean(axis=1) / (d.std(axis=1, ddof=1) / math.sqrt(n))
    return float(np.mean(np.abs(t) > stats.t.ppf(0.975, n - 1)))


def test_ten_pairs_detect_about_one_standard_deviation():
    dz = power.min_detectable_dz(10)
    assert dz == pytest.approx(0.996, abs=1e-3)
    assert _simulated_power(dz, 10) == pytest.approx(0.80, abs=0.012)
    assert _simulated_power(0.447, 10) == pytest.approx(power.paired_t_power(0.447, 10),
                                                        abs=0.012)


def test_pairs_needed_is_the_first_n_with_enough_power():
    n = power.pairs_needed(-0.447)
    assert n == 42
    assert power.paired_t_power(0.447, n) >= 0.8 > power.paired_t_power(0.447, n - 1)
    assert power.pairs_needed(0.0) is None


def test_min_detectable_effect_falls_with_n():
    values = [power.min_detectable_dz(n) for n in (2, 3, 5, 10, 30, 100)]
    assert values == sorted(values, reverse=True)


def test_sign_test_with_ten_needs_nine_to_agree():
    assert power.sign_test_min_agreeing(10) == 9
    p9 = 2 * sum(math.comb(10, i) for i in (9, 10)) / 2 ** 10
    p8 = 2 * sum(math.comb(10, i) for i in (8, 9, 10)) / 2 ** 10
    assert p9 <= 0.05 < p8
    assert power.sign_test_min_agreeing(5) is None          # 5 of 5 gives p = 0.0625
    share = power.sign_test_min_share(10)
    direct = sum(math.comb(10, k) * share ** k * (1 - share) ** (10 - k) for k in (9, 10)) \
        + sum(math.comb(10, k) * share ** k * (1 - share) ** (10 - k) for k in (0, 1))
    assert direct == pytest.approx(0.8, abs=1e-6)
    assert 0.91 < share < 0.93
