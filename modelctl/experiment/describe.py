"""Descriptive statistics of one sample and its confidence interval (thesis eq. 9.1-9.2).

Mean, sample standard deviation (n - 1 in the denominator, as the thesis's Tables 9.2-9.3
use), mode, and the interval x̄ ± t·S_x̄ with S_x̄ = s/√n (eq. 9.2) and Student's t at
n - 1 degrees of freedom from ``scipy.stats.t`` (eq. 9.1).

Two conventions for t:

- ``"two-sided"`` (default): t = t_{(1+L)/2, n-1}, the proper two-sided interval at level L.
- ``"thesis"``: t = t_{L, n-1} rounded to two decimals, the value the thesis's Tables 9.4-9.5
  used (a one-sided quantile read from a printed table: 1.38 for L = 0.90 and n = 10, which
  makes the interval a two-sided 80 % one; see docs/thesis-errata.md E9).
"""

from __future__ import annotations

import math
from collections import Counter
from dataclasses import dataclass

import numpy as np
from scipy import stats

from modelctl.errors import InputError

CONVENTIONS: tuple[str, ...] = ("two-sided", "thesis")


@dataclass(frozen=True)
class Interval:
    """lower < μ < upper at ``level`` (eq. 9.1), and the t used."""

    level: float
    convention: str
    t: float
    df: int
    lower: float
    upper: float
    coverage: float     # the two-sided confidence this t actually gives: 2 F(t) - 1

    def as_dict(self) -> dict[str, float | int | str]:
        return {"level": self.level, "convention": self.convention, "t": self.t,
                "df": self.df, "lower": self.lower, "upper": self.upper,
                "coverage": self.coverage}


@dataclass(frozen=True)
class Summary:
    n: int
    mean: float
    sd: float | None              # sample standard deviation (ddof = 1); None if n < 2
    sem: float | None             # S_x̄ = s / √n (eq. 9.2)
    median: float
    mode: tuple[float, ...]       # most frequent values; empty when no value repeats
    mode_count: int
    interval: Interval | None

    def as_dict(self) -> dict[str, object]:
        return {"n": self.n, "mean": self.mean, "sd": self.sd, "sem": self.sem,
                "median": self.median, "mode": list(self.mode), "mode_count": self.mode_count,
                "ci": None if self.interval is None else self.interval.as_dict()}


def t_value(level: float, df: int, convention: str = "two-sided") -> float:
    """Student's t for an interval at ``level`` with ``df`` degrees of freedom."""
    check_level(level)
    if convention == "two-sided":
        return float(stats.t.ppf(0.5 + level / 2.0, df))
    if convention == "thesis":
        return round(float(stats.t.ppf(level, df)), 2)
    raise InputError(f"unknown convention {convention!r}: use one of {', '.join(CONVENTIONS)}")


def check_level(level: float) -> float:
    if not (isinstance(level, int | float) and math.isfinite(level) and 0.5 <= level < 1):
        raise InputError(f"confidence level {level!r} must be a fraction in [0.5, 1), "
                         "e.g. 0.9 for 90 %")
    return float(level)


def interval(values: np.ndarray, level: float, convention: str = "two-sided") -> Interval:
    """The confidence interval of the mean of ``values`` (eq. 9.1, 9.2); needs n >= 2."""
    x = np.asarray(values, dtype=float)
    n = x.size
    if n < 2:
        raise InputError(f"a confidence interval needs at least 2 values, not {n}")
    df = n - 1
    t = t_value(level, df, convention)
    sem = float(np.std(x, ddof=1)) / math.sqrt(n)
    mean = float(np.mean(x))
    return Interval(level, convention, t, df, mean - t * sem, mean + t * sem,
                    float(2.0 * stats.t.cdf(t, df) - 1.0))


def summarize(values: np.ndarray, level: float, convention: str = "two-sided") -> Summary:
    """Mean, sd, mode and interval of the finite values (missing values, NaN, left out)."""
    x = np.asarray(values, dtype=float)
    x = x[np.isfinite(x)]
    n = x.size
    if n == 0:
        raise InputError("no values to summarise")
    counts = Counter(x.tolist())
    top = max(counts.values())
    mode = tuple(sorted(v for v, c in counts.items() if c == top)) if top > 1 else ()
    sd = float(np.std(x, ddof=1)) if n >= 2 else None
    return Summary(n=n, mean=float(np.mean(x)), sd=sd,
                   sem=None if sd is None else sd / math.sqrt(n),
                   median=float(np.median(x)), mode=mode, mode_count=top if mode else 1,
                   interval=interval(x, level, convention) if n >= 2 else None)
