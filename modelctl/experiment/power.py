"""What a paired study of n participants can detect: power of the paired t-test and the sign test.

Paired t-test of the differences (two-sided, level alpha): under a true standardised
effect d_z = mean difference / sd of differences, t follows a noncentral t with n - 1
degrees of freedom and noncentrality d_z √n (``scipy.stats.nct``). The sign test (for
the ordinal score) counts the participants who rate one strategy higher: Binomial(n, p).
"""

from __future__ import annotations

import math

from scipy import optimize, stats

from modelctl.errors import InputError


def paired_t_power(dz: float, n: int, alpha: float = 0.05) -> float:
    """Probability that a two-sided paired t-test at ``alpha`` rejects when the effect is dz."""
    _check(n, 2)
    df = n - 1
    crit = float(stats.t.ppf(1.0 - alpha / 2.0, df))
    nc = abs(dz) * math.sqrt(n)
    upper = float(stats.nct.sf(crit, df, nc))
    if not math.isfinite(upper):
        upper = 1.0 - float(stats.nct.cdf(crit, df, nc))
    lower = float(stats.nct.cdf(-crit, df, nc))    # the wrong-sign tail: tiny, may underflow
    return upper + (lower if math.isfinite(lower) else 0.0)


def min_detectable_dz(n: int, alpha: float = 0.05, power: float = 0.8) -> float:
    """The smallest |d_z| a paired t-test of n pairs detects with the given power."""
    _check(n, 2)
    hi = 0.5
    while paired_t_power(hi, n, alpha) < power:    # bracket the root; power grows with d_z
        hi *= 2.0
    return float(optimize.brentq(lambda dz: paired_t_power(dz, n, alpha) - power, 1e-9, hi,
                                 xtol=1e-10))


def pairs_needed(dz: float, alpha: float = 0.05, power: float = 0.8,
                 limit: int = 100_000) -> int | None:
    """The fewest pairs for which the paired t-test detects |d_z| with the power; None if
    d_z is 0 or more than ``limit`` pairs would be needed."""
    if dz == 0 or not math.isfinite(dz) or paired_t_power(dz, limit, alpha) < power:
        return None
    lo, hi = 2, limit                       # power grows with n: bisect on the first n
    while lo < hi:
        mid = (lo + hi) // 2
        if paired_t_power(dz, mid, alpha) >= power:
            hi = mid
        else:
            lo = mid + 1
    return lo


def sign_test_min_agreeing(n: int, alpha: float = 0.05) -> int | None:
    """The fewest of n participants who must prefer the same strategy for a two-sided sign
    test to reach p <= alpha; None if even n of n is not enough."""
    _check(n, 1)
    for k in range(math.ceil(n / 2), n + 1):
        if stats.binomtest(k, n, 0.5).pvalue <= alpha:
            return k
    return None


def sign_test_power(share: float, n: int, alpha: float = 0.05) -> float:
    """Power of the two-sided sign test when a fraction ``share`` of people prefer one side."""
    k = sign_test_min_agreeing(n, alpha)
    if k is None:
        return 0.0
    dist = stats.binom(n, share)
    return float(dist.sf(k - 1) + dist.cdf(n - k))


def sign_test_min_share(n: int, alpha: float = 0.05, power: float = 0.8) -> float | None:
    """The smallest preference share (> 0.5) that the sign test detects with the power."""
    if sign_test_power(1.0 - 1e-12, n, alpha) < power:
        return None
    return float(optimize.brentq(lambda p: sign_test_power(p, n, alpha) - power, 0.5,
                                 1.0 - 1e-12, xtol=1e-10))


def _check(n: int, least: int) -> None:
    if n < least:
        raise InputError(f"a power figure needs at least {least} pairs, not {n}")
