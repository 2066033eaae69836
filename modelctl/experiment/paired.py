"""The paired comparison of two strategies that every participant used (beyond thesis §9).

For each participant the difference d = a - b. Time (an interval scale): paired t-test,
its confidence interval of the mean difference, Cohen's d_z = mean(d) / sd(d), and the
Wilcoxon signed-rank test. Score (ordinal): the Wilcoxon signed-rank test and the sign
test; no mean-based test. Effect size of a Wilcoxon test: the matched-pairs rank-biserial
correlation r = (W+ - W-) / (W+ + W-) (+1: every nonzero difference favours a > b).

Wilcoxon p-values: zero differences are dropped (Wilcoxon's convention); exact when the
nonzero differences are distinct; with ties the exact permutation distribution over all
2^n sign flips of the midranks when n <= 16, else the normal approximation. The
method used is reported.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
from scipy import stats

from modelctl.experiment.describe import Interval, interval

#: Largest number of nonzero differences for which tied data get the full permutation test.
EXACT_PERMUTATION_MAX = 16


@dataclass(frozen=True)
class Wilcoxon:
    statistic: float          # min(W+, W-), scipy's two-sided statistic
    w_plus: float
    w_minus: float
    n_nonzero: int
    p: float
    method: str               # "exact", "exact permutation (ties)", "normal approximation"
    rank_biserial: float | None

    def as_dict(self) -> dict[str, object]:
        return dict(self.__dict__)


@dataclass(frozen=True)
class Paired:
    measure: str
    a: str
    b: str
    participants: tuple[str, ...]        # the complete pairs used
    differences: tuple[float, ...]       # a - b per participant
    a_higher: int
    b_higher: int
    equal: int
    median_difference: float
    sign_test_p: float | None
    wilcoxon: Wilcoxon
    mean_difference: float | None = None          # interval measures only (time)
    sd_difference: float | None = None
    ci: Interval | None = None
    t: float | None = None
    df: int | None = None
    t_test_p: float | None = None
    cohen_dz: float | None = None

    def as_dict(self) -> dict[str, object]:
        out = {k: v for k, v in self.__dict__.items() if k not in ("wilcoxon", "ci")}
        out["participants"] = list(self.participants)
        out["differences"] = list(self.differences)
        out["wilcoxon"] = self.wilcoxon.as_dict()
        out["ci"] = None if self.ci is None else self.ci.as_dict()
        return out


def compare(measure: str, a: str, b: str, participants: tuple[str, ...], a_values: np.ndarray,
            b_values: np.ndarray, *, level: float, convention: str = "two-sided",
            ordinal: bool) -> Paired | None:
    """The paired comparison over the participants who have both values; None if fewer
    than two such pairs."""
    xa = np.asarray(a_values, dtype=float)
    xb = np.asarray(b_values, dtype=float)
    both = np.isfinite(xa) & np.isfinite(xb)
    if both.sum() < 2:
        return None
    d = xa[both] - xb[both]
    n = d.size
    up, down = int((d > 0).sum()), int((d < 0).sum())
    sign_p = float(stats.binomtest(up, up + down, 0.5).pvalue) if up + down else None
    fields: dict[str, object] = {}
    if not ordinal:
        sd = float(np.std(d, ddof=1))
        mean = float(np.mean(d))
        fields = {"mean_difference": mean, "sd_difference": sd,
                  "ci": interval(d, level, convention), "df": n - 1}
        if sd > 0:              # all differences alike: no t statistic, no d_z
            res = stats.ttest_rel(xa[both], xb[both])
            fields |= {"t": float(res.statistic), "t_test_p": float(res.pvalue),
                       "cohen_dz": mean / sd}
    return Paired(measure=measure, a=a, b=b,
                  participants=tuple(p for p, ok in zip(participants, both, strict=True) if ok),
                  differences=tuple(d.tolist()), a_higher=up, b_higher=down,
                  equal=n - up - down, median_difference=float(np.median(d)),
                  sign_test_p=sign_p, wilcoxon=signed_rank(d), **fields)  # type: ignore[arg-type]


def signed_rank(d: np.ndarray) -> Wilcoxon:
    """The Wilcoxon signed-rank test of the differences ``d`` (zeros dropped)."""
    d = np.asarray(d, dtype=float)
    nz = d[d != 0]
    n = nz.size
    if n == 0:
        return Wilcoxon(0.0, 0.0, 0.0, 0, 1.0, "no nonzero differences", None)
    ranks = stats.rankdata(np.abs(nz))
    w_plus = float(ranks[nz > 0].sum())
    w_minus = float(ranks[nz < 0].sum())
    ties = np.unique(np.abs(nz)).size < n
    if not ties:
        method, arg = "exact", "exact"
    elif n <= EXACT_PERMUTATION_MAX:
        method, arg = ("exact permutation (ties)",
                       stats.PermutationMethod(n_resamples=2 ** n))
    else:
        method, arg = "normal approximation", "asymptotic"
    res = stats.wilcoxon(nz, method=arg)
    return Wilcoxon(statistic=float(res.statistic), w_plus=w_plus, w_minus=w_minus,
                    n_nonzero=n, p=min(1.0, float(res.pvalue)), method=method,
                    rank_biserial=(w_plus - w_minus) / (w_plus + w_minus))


def describe_effect(rank_biserial: float | None) -> str:
    """A plain word for the size of a rank-biserial correlation (|r| < .1 / .3 / .5)."""
    if rank_biserial is None or math.isnan(rank_biserial):
        return "none"
    r = abs(rank_biserial)
    return ("negligible" if r < 0.1 else "small" if r < 0.3 else "medium" if r < 0.5
            else "large")
