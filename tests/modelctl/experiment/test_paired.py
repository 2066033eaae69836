"""The paired comparison against independent computations: the paired t by its formula,
the Wilcoxon p by enumerating every sign flip, the sign test by binomial sums."""

from __future__ import annotations

import itertools
import math

import numpy as np
import pytest
from scipy import stats

from modelctl.experiment.paired import compare, signed_rank


def _enumerated_wilcoxon(d):
    """Two-sided p of the signed-rank statistic over all 2^n sign flips of the midranks."""
    d = [v for v in d if v != 0]
    a = [abs(v) for v in d]
    order = sorted(a)
    ranks = [sum(i + 1 for i, o in enumerate(order) if o == v) / order.count(v) for v in a]
    total = sum(ranks)
    w_plus = sum(r for r, v in zip(ranks, d, strict=True) if v > 0)
    observed = abs(w_plus - total / 2)
    hits = count = 0
    for signs in itertools.product((0, 1), repeat=len(d)):
        w = sum(r for r, s in zip(ranks, signs, strict=True) if s)
        hits += abs(w - total / 2) >= observed - 1e-9
        count += 1
    return w_plus, total - w_plus, hits / count


def _sign_test(k, n):
    tail = sum(math.comb(n, i) for i in range(min(k, n - k) + 1)) / 2 ** n
    return min(1.0, 2 * tail)


@pytest.mark.parametrize("seed, n", [(11, 6), (12, 10), (13, 12)])
def test_time_comparison_on_generated_pairs(seed, n):
    rng = np.random.default_rng(seed)
    a = rng.lognormal(4.6, 0.4, size=n)
    b = a * rng.lognormal(0.2, 0.5, size=n)
    res = compare("time_s", "x", "y", tuple(map(str, range(n))), a, b, level=0.9,
                  ordinal=False)
    d = (a - b).tolist()
    mean = sum(d) / n
    sd = math.sqrt(sum((v - mean) ** 2 for v in d) / (n - 1))
    t = mean / (sd / math.sqrt(n))
    assert res.mean_difference == pytest.approx(mean, rel=1e-12)
    assert res.sd_difference == pytest.approx(sd, rel=1e-12)
    assert res.t == pytest.approx(t, rel=1e-10) and res.df == n - 1
    assert res.t_test_p == pytest.approx(2 * stats.t.sf(abs(t), n - 1), rel=1e-9)
    assert res.cohen_dz == pytest.approx(mean / sd, rel=1e-12)
    half = stats.t.ppf(0.95, n - 1) * sd / math.sqrt(n)
    assert res.ci.lower == pytest.approx(mean - half) and res.ci.upper == pytest.approx(
        mean + half)
    w_plus, w_minus, p = _enumerated_wilcoxon(d)
    assert res.wilcoxon.method == "exact"
    assert (res.wilcoxon.w_plus, res.wilcoxon.w_minus) == (w_plus, w_minus)
    assert res.wilcoxon.p == pytest.approx(p, rel=1e-9)
    assert res.wilcoxon.rank_biserial == pytest.approx((w_plus - w_minus) / (w_plus + w_minus))
    k = sum(v > 0 for v in d)
    assert res.a_higher == k and res.sign_test_p == pytest.approx(_sign_test(k, n))


@pytest.mark.parametrize("d", [
    [1, -1, 2, -1, 1, 2, -2, -1, 1, 2],          # the thesis's score differences (ties)
    [1, 1, 1, 2, 0, -1, 3, 1, 0],                # ties and zeros
    [2, 2, 2, 2, 2],                             # every difference alike
])
def test_wilcoxon_with_ties_is_the_exact_permutation_p(d):
    w = signed_rank(np.array(d, dtype=float))
    w_plus, w_minus, p = _enumerated_wilcoxon(d)
    assert w.method == "exact permutation (ties)"
    assert w.n_nonzero == sum(v != 0 for v in d)
    assert (w.w_plus, w.w_minus) == (w_plus, w_minus)
    assert w.p == pytest.approx(p, rel=1e-9)


def test_score_comparison_has_no_mean_based_test_and_skips_missing_pairs():
    a = np.array([3, 4, np.nan, 2, 5, 4.0])
    b = np.array([2, 4, 3, 3, 1, np.nan])
    res = compare("score", "p", "q", ("1", "2", "3", "4", "5", "6"), a, b, level=0.9,
                  ordinal=True)
    assert res.participants == ("1", "2", "4", "5")
    assert res.differences == (1.0, 0.0, -1.0, 4.0)
    assert (res.a_higher, res.b_higher, res.equal) == (2, 1, 1)
    assert res.t is None and res.ci is None and res.cohen_dz is None
    assert res.sign_test_p == pytest.approx(_sign_test(2, 3))


def test_fewer_than_two_pairs_gives_no_comparison():
    assert compare("time_s", "a", "b", ("1", "2"), np.array([1.0, np.nan]),
                   np.array([2.0, 3.0]), level=0.9, ordinal=False) is None


def test_no_nonzero_difference():
    w = signed_rank(np.zeros(4))
    assert w.p == 1.0 and w.n_nonzero == 0 and w.rank_biserial is None
