"""Thesis §9.2 as printed, and its check against the raw data of Table 9.1.

``PRINTED`` transcribes every number of Tables 9.2-9.5 as the thesis prints it (strings, so
that the printed precision is kept); ``CLAIMS`` quotes the statements of §9.2 that the
data can confirm or refute. :func:`check_tables` recomputes each printed number from Table
9.1 and says whether it matches to the printed precision, and why not;
:func:`implied_t` finds which Student's t the printed intervals were built with. The
findings are recorded in docs/thesis-errata.md (E8-E12).
"""

from __future__ import annotations

import math
from collections.abc import Callable
from dataclasses import dataclass

import numpy as np
from scipy import stats

from modelctl.experiment.describe import interval, summarize, t_value
from modelctl.experiment.paired import compare
from modelctl.experiment.table import StudyTable

#: The level the thesis states for Tables 9.4 and 9.5 ("90.0%").
STATED_LEVEL = 0.90
#: The strategies of the thesis, in the column order of Table 9.1.
A, B = "ppc", "bpsc"


@dataclass(frozen=True)
class Printed:
    """One number as the thesis prints it."""

    table: str           # "9.2" ... "9.5"
    quantity: str        # "mean", "sd", "mode", "ci_lower", "ci_upper"
    measure: str         # "time_s" or "score"
    strategy: str        # "ppc" or "bpsc"
    text: str            # exactly as printed

    @property
    def value(self) -> float:
        return float(self.text)

    @property
    def decimals(self) -> int:
        return len(self.text.split(".")[1]) if "." in self.text else 0

    @property
    def key(self) -> str:
        return f"{self.table}:{self.quantity}:{self.measure}:{self.strategy}"


def _p(table: str, quantity: str, measure: str, ppc: str, bpsc: str) -> tuple[Printed, ...]:
    return (Printed(table, quantity, measure, A, ppc), Printed(table, quantity, measure, B, bpsc))


#: Tables 9.2-9.5 of the thesis, transcribed from its text (Table 9.4 is PPC, 9.5 BPSC).
PRINTED: tuple[Printed, ...] = (
    *_p("9.2", "mean", "time_s", "107.4750", "166.4250"),
    *_p("9.2", "sd", "time_s", "42.9739", "144.0173"),
    *_p("9.3", "mean", "score", "3.1", "2.7"),
    *_p("9.3", "sd", "score", "0.9944", "1.595"),
    *_p("9.3", "mode", "score", "3", "2"),
    Printed("9.4", "ci_lower", "time_s", A, "88.72"),
    Printed("9.4", "ci_upper", "time_s", A, "126.23"),
    Printed("9.4", "ci_lower", "score", A, "2.67"),
    Printed("9.4", "ci_upper", "score", A, "3.53"),
    Printed("9.5", "ci_lower", "time_s", B, "103.58"),
    Printed("9.5", "ci_upper", "time_s", B, "229.27"),
    Printed("9.5", "ci_lower", "score", B, "2.19"),
    Printed("9.5", "ci_upper", "score", B, "3.21"),
)


@dataclass(frozen=True)
class CellCheck:
    printed: Printed
    computed: float | None
    matches: bool
    reason: str | None       # why it does not match (None when it matches)
    thesis_convention: float | None = None     # interval bounds: with the thesis's t
    matches_thesis_convention: bool | None = None

    def as_dict(self) -> dict[str, object]:
        p = self.printed
        return {"key": p.key, "table": p.table, "quantity": p.quantity, "measure": p.measure,
                "strategy": p.strategy, "printed": p.text, "decimals": p.decimals,
                "computed": self.computed, "matches": self.matches, "reason": self.reason,
                "thesis_convention": self.thesis_convention,
                "matches_thesis_convention": self.matches_thesis_convention}


def agrees(computed: float, printed: Printed) -> bool:
    """True if ``computed`` rounds to the printed number at the printed precision."""
    return abs(computed - printed.value) <= 0.5 * 10.0 ** -printed.decimals + 1e-9


def t_range(printed_lower: Printed, printed_upper: Printed, mean: float,
            sem: float) -> tuple[float, float]:
    """The t values that reproduce both printed bounds of x̄ ± t·S_x̄ to their precision."""
    lo, hi = 0.0, math.inf
    for p, sign in ((printed_lower, -1.0), (printed_upper, 1.0)):
        h = 0.5 * 10.0 ** -p.decimals
        a, b = sorted((sign * (p.value - h - mean) / sem, sign * (p.value + h - mean) / sem))
        lo, hi = max(lo, a), min(hi, b)
    return lo, hi


@dataclass(frozen=True)
class ImpliedT:
    """The Student's t the printed intervals of Tables 9.4-9.5 were built with."""

    lower: float                 # every t in [lower, upper] reproduces all printed bounds
    upper: float
    per_interval: dict[str, tuple[float, float]]
    df: int
    thesis_t: float              # t_{0.90, df} rounded to two decimals (convention "thesis")
    one_sided_t: float           # t_{0.90, df}, unrounded
    two_sided_t: float           # t_{0.95, df}, the proper two-sided 90 % value
    coverage: tuple[float, float]   # two-sided confidence of [lower, upper]: 2 F(t) - 1

    def as_dict(self) -> dict[str, object]:
        return {"lower": self.lower, "upper": self.upper, "df": self.df,
                "per_interval": {k: list(v) for k, v in self.per_interval.items()},
                "thesis_t": self.thesis_t, "one_sided_t": self.one_sided_t,
                "two_sided_t": self.two_sided_t,
                "two_sided_coverage": list(self.coverage),
                "consistent_with_thesis_t": self.lower <= self.thesis_t <= self.upper,
                "consistent_with_one_sided_t": self.lower <= self.one_sided_t <= self.upper,
                "consistent_with_two_sided_t": self.lower <= self.two_sided_t <= self.upper}


def implied_t(table: StudyTable) -> ImpliedT:
    """Intersect the t ranges that reproduce each printed interval of Tables 9.4-9.5."""
    per: dict[str, tuple[float, float]] = {}
    n = len(table.participants)
    for lower in (p for p in PRINTED if p.quantity == "ci_lower"):
        upper = next(p for p in PRINTED if p.quantity == "ci_upper" and p.table == lower.table
                     and p.measure == lower.measure)
        x = table.column(lower.measure, lower.strategy)
        per[f"{lower.measure}:{lower.strategy}"] = t_range(
            lower, upper, float(np.mean(x)), float(np.std(x, ddof=1)) / math.sqrt(x.size))
    lo = max(v[0] for v in per.values())
    hi = min(v[1] for v in per.values())
    df = n - 1
    return ImpliedT(lo, hi, per, df, t_value(STATED_LEVEL, df, "thesis"),
                    float(stats.t.ppf(STATED_LEVEL, df)),
                    t_value(STATED_LEVEL, df, "two-sided"),
                    (float(2 * stats.t.cdf(lo, df) - 1), float(2 * stats.t.cdf(hi, df) - 1)))


def _computed(table: StudyTable, p: Printed, convention: str) -> float | None:
    x = table.column(p.measure, p.strategy)
    s = summarize(x, STATED_LEVEL, convention)
    if p.quantity == "mean":
        return s.mean
    if p.quantity == "sd":
        return s.sd
    if p.quantity == "mode":
        return s.mode[0] if len(s.mode) == 1 else None
    ci = interval(x, STATED_LEVEL, convention)
    return ci.lower if p.quantity == "ci_lower" else ci.upper


def check_tables(table: StudyTable) -> list[CellCheck]:
    """Every printed number of Tables 9.2-9.5 against the data, with the reason of a mismatch.

    Intervals are compared with the proper two-sided interval at the stated level; a
    mismatch says whether the thesis's own convention (:data:`describe.CONVENTIONS`)
    reproduces the number and which t the printed bounds imply.
    """
    t_used = implied_t(table)
    out = []
    for p in PRINTED:
        value = _computed(table, p, "two-sided")
        extra: dict[str, object] = {}
        if p.quantity.startswith("ci_"):
            thesis = _computed(table, p, "thesis")
            extra = {"thesis_convention": thesis,
                     "matches_thesis_convention": thesis is not None and agrees(thesis, p)}
        if value is not None and agrees(value, p):
            out.append(CellCheck(p, value, True, None, **extra))  # type: ignore[arg-type]
        else:
            out.append(CellCheck(p, value, False, _reason(table, p, value, t_used),
                                 **extra))  # type: ignore[arg-type]
    return out


def _reason(table: StudyTable, p: Printed, value: float | None, t_used: ImpliedT) -> str:
    if value is None:
        return "the data have no single mode"
    if p.quantity.startswith("ci_"):
        thesis = _computed(table, p, "thesis")
        assert thesis is not None
        how = "reproduces it" if agrees(thesis, p) else f"gives {thesis:.{p.decimals}f}"
        return (f"not a two-sided {STATED_LEVEL:.0%} bound: that is {value:.{p.decimals}f} "
                f"(t = {t_used.two_sided_t:.4f}); the printed intervals imply t in "
                f"[{t_used.lower:.5f}, {t_used.upper:.5f}], a two-sided "
                f"{t_used.coverage[0]:.2%}-{t_used.coverage[1]:.2%} interval; the thesis "
                f"convention t = {t_used.thesis_t:.2f} (t_{{{STATED_LEVEL}, {t_used.df}}} = "
                f"{t_used.one_sided_t:.4f} rounded) {how}")
    reason = f"the data give {value:.{max(p.decimals, 4)}f}"
    dropped = _dropped_digit(value, p)
    if dropped is not None:
        reason += f", printed with a digit missing ({dropped} → {p.text})"
    if p.quantity == "sd":
        x = table.column(p.measure, p.strategy)
        lower = next(q for q in PRINTED if q.quantity == "ci_lower" and q.measure == p.measure
                     and q.strategy == p.strategy)
        upper = next(q for q in PRINTED if q.quantity == "ci_upper" and q.measure == p.measure
                     and q.strategy == p.strategy)
        lo, hi = t_range(lower, upper, float(np.mean(x)), p.value / math.sqrt(x.size))
        reason += (f"; the printed interval {lower.text} < μ < {upper.text} was built with "
                   f"the data's value, not the printed one (with {p.text} it would need t in "
                   f"[{lo:.3f}, {hi:.3f}] instead of ≈ {t_used.thesis_t:.2f})")
    return reason


def _dropped_digit(value: float, p: Printed) -> str | None:
    """The correct figure if the printed text is it with one digit left out."""
    for decimals in range(p.decimals, p.decimals + 3):
        full = f"{value:.{decimals}f}"
        for i, ch in enumerate(full):
            if ch.isdigit() and full[:i] + full[i + 1:] == p.text:
                return full
    return None


# ---------------------------------------------------------------- the claims of §9.2 ----

@dataclass(frozen=True)
class Claim:
    id: str
    quote: str                                          # the thesis's words
    check: Callable[[StudyTable], tuple[str, str]]      # -> (status, what the data show)


#: "holds": the data confirm it; "fails": the data refute it; "unsupported": true of these
#: ten participants but not shown by them (not significant or not testable);
#: "unverifiable": needs data Table 9.1 does not hold.
STATUSES = ("holds", "fails", "unsupported", "unverifiable")


def _col(t: StudyTable, m: str, s: str) -> np.ndarray:
    return t.column(m, s)


def _ids(t: StudyTable, mask: np.ndarray) -> str:
    return ", ".join(p for p, ok in zip(t.participants, mask, strict=True) if ok)


def _count(t: StudyTable, measure: str, first: str, second: str, quote_n: int) -> tuple[str, str]:
    mask = _col(t, measure, first) > _col(t, measure, second)
    k = int(mask.sum())
    word = "score" if measure == "score" else "time"
    return ("holds" if k == quote_n else "fails",
            f"{k} of {mask.size} have a higher {first.upper()} than {second.upper()} {word} "
            f"(participants {_ids(t, mask)})")


def _bpsc_higher_and_faster(t: StudyTable) -> tuple[str, str]:
    higher = _col(t, "score", B) > _col(t, "score", A)
    faster = _col(t, "time_s", B) < _col(t, "time_s", A)
    k_fast = int((higher & faster).sum())
    k_slow = int((higher & ~faster).sum())
    ok = k_fast == int(higher.sum()) - 1 and k_slow == 1
    return ("holds" if ok else "fails",
            f"of the {int(higher.sum())} who scored BPSC higher, {k_fast} were faster with BPSC "
            f"(participants {_ids(t, higher & faster)}) and {k_slow} slower "
            f"(participant {_ids(t, higher & ~faster)}): 'these scores came from those who took "
            "less time' is true of all but the one the next sentence names")


def _modes(t: StudyTable) -> tuple[str, str]:
    ma = summarize(_col(t, "score", A), STATED_LEVEL).mode
    mb = summarize(_col(t, "score", B), STATED_LEVEL).mode
    return ("holds" if ma == (3.0,) and mb == (2.0,) else "fails",
            f"modes: PPC {', '.join(f'{v:g}' for v in ma)}, BPSC {', '.join(f'{v:g}' for v in mb)}")


def _high_end(t: StudyTable) -> tuple[str, str]:
    a, b = _col(t, "score", A), _col(t, "score", B)
    a4, a5, b_high = int((a == 4).sum()), int((a == 5).sum()), int((b >= 4).sum())
    ok = a4 >= 2 and a5 == 1 and b_high == 2 and a4 + a5 > b_high
    return ("holds" if ok else "fails",
            f"PPC: {a4} fours and {a5} five; BPSC: {b_high} scores of 4 or 5")


def _order(t: StudyTable) -> tuple[str, str]:
    orders = set(t.orders.values()) if t.orders else {(A, B)}   # §9.2: "PPC strategy run first"
    if len(orders) == 1:
        return ("unsupported", "every participant ran PPC first (§9.2), so order and strategy "
                "are confounded: no data can separate an order effect from a strategy effect, "
                "and the 6-4 split of scores says nothing about order")
    return ("unverifiable", f"{len(orders)} run orders occur")


def _last_participant(t: StudyTable) -> tuple[str, str]:
    i = len(t.participants) - 1
    a, b = float(_col(t, "time_s", A)[i]), float(_col(t, "time_s", B)[i])

    def mmss(s: float) -> str:
        return f"{int(s // 60)} min {s - 60 * (s // 60):g} s"

    ok = a == 103.75 and b == 447.25 and int(a // 60) == 1 and int(a % 60) == 43
    wrong_b = not (int(b // 60) == 7 and int(b % 60) == 47)
    return ("fails" if wrong_b or not ok else "holds",
            f"participant {t.participants[i]}: PPC {a:g} s = {mmss(a)}, BPSC {b:g} s = "
            f"{mmss(b)}, not '7 minutes 47 seconds' (that would be 467 s); the wires cut "
            "are not in Table 9.1")


def _paired_claim(t: StudyTable, measure: str, ordinal: bool) -> tuple[str, str]:
    res = compare(measure, A, B, t.participants, _col(t, measure, A), _col(t, measure, B),
                  level=STATED_LEVEL, ordinal=ordinal)
    assert res is not None
    ma, mb = float(np.mean(_col(t, measure, A))), float(np.mean(_col(t, measure, B)))
    better = ma < mb if measure == "time_s" else ma > mb
    tests = f"Wilcoxon signed-rank p = {res.wilcoxon.p:.3f}"
    if res.t_test_p is not None:
        tests = f"paired t-test p = {res.t_test_p:.3f}, " + tests
    else:
        tests += f", sign test p = {res.sign_test_p:.3f}"
    significant = min(p for p in (res.t_test_p, res.wilcoxon.p, res.sign_test_p)
                      if p is not None) <= 0.05
    status = "holds" if better and significant else "unsupported" if better else "fails"
    return (status, f"means PPC {ma:.4g}, BPSC {mb:.4g}; {tests}: "
            + ("significant at 5 %" if significant else "not significant at 5 %"))


def _prediction_coverage(t: StudyTable, measure: str, strategy: str, table: str) -> tuple[str, str]:
    x = _col(t, measure, strategy)
    n = x.size
    sd = float(np.std(x, ddof=1))
    lower = next(p for p in PRINTED if p.table == table and p.measure == measure
                 and p.quantity == "ci_lower")
    half = float(np.mean(x)) - lower.value
    confidence = float(2 * stats.t.cdf(half / (sd / math.sqrt(n)), n - 1) - 1)
    # a new sample's mean differs from this one's by x̄_new - x̄, of standard error s √(2/n)
    cover = float(2 * stats.t.cdf(half / (sd * math.sqrt(2 / n)), n - 1) - 1)
    ci = interval(x, STATED_LEVEL)
    return ("fails", f"the printed range is a two-sided {confidence:.1%} confidence interval "
            f"for μ (90 %: {ci.lower:.2f} < μ < {ci.upper:.2f}); as a range for the mean of a "
            f"new sample of {n} it would hold about {cover:.0%} of them, not 90 %")


def _unverifiable_wire(t: StudyTable) -> tuple[str, str]:
    a = _col(t, "time_s", A)
    i = int(np.argmax(a))
    rest = float(np.delete(a, i).mean())
    return ("unverifiable", f"the longest PPC time is participant {t.participants[i]} "
            f"({a[i]:g} s); without them the PPC mean is {rest:.1f} s instead of "
            f"{a.mean():.1f} s; the wires cut are not in Table 9.1")


def _p10(t: StudyTable) -> tuple[str, str]:
    b = _col(t, "time_s", B)
    i = len(t.participants) - 1
    rest = float(np.delete(b, i).mean())
    return ("holds" if int(np.argmax(b)) == i else "fails",
            f"participant {t.participants[i]}'s {b[i]:g} s is the longest BPSC time; without "
            f"it the BPSC mean is {rest:.1f} s instead of {b.mean():.1f} s")


CLAIMS: tuple[Claim, ...] = (
    Claim("scores_mean", "The average scores for the PPC and BPSC indicate users thought the "
          "PPC strategy was easiest to use for the given task.",
          lambda t: _paired_claim(t, "score", True)),
    Claim("bpsc_higher_score", "Only four of the ten participants gave the BPSC strategy a "
          "higher score than the PPC strategy.", lambda t: _count(t, "score", B, A, 4)),
    Claim("bpsc_higher_and_faster", "It is interesting to note that these scores came from "
          "those who took less time to cut the wires with BPSC than PPC. One of those four "
          "users did give BPSC a higher score despite taking longer with that command "
          "strategy.", _bpsc_higher_and_faster),
    Claim("modes", "The most frequently given scores for the PPC and BPSC strategies "
          "respectively were 3 and 2.", _modes),
    Claim("high_end_scores", "The PPC strategy received more higher end scores (4's and one "
          "5) than BPSC which only received two scores from that part of the scoring "
          "spectrum.", _high_end),
    Claim("ppc_higher_score", "The fact that only six of the ten participants gave PPC "
          "strategy a higher score", lambda t: _count(t, "score", A, B, 6)),
    Claim("order_effect", "shows there is at most a weak correlation between the given scores "
          "and which command strategy was tested first. The order of the experiment had very "
          "little effect on the outcome of the experiment.", _order),
    Claim("ppc_score_interval", "There is at least 90.0% confidence that the if experiments "
          "were conducted again with another ten random participants, the range of 2.67 < μ "
          "< 3.53 would contain the true population mean.",
          lambda t: _prediction_coverage(t, "score", A, "9.4")),
    Claim("bpsc_score_interval", "it is believed that mean score for 90.0% of the new cases "
          "would fall in the range of 2.19 < μ < 3.21.",
          lambda t: _prediction_coverage(t, "score", B, "9.5")),
    Claim("time_mean", "From the above Table 2, the average time PPC is much lower than that "
          "for BPSC.", lambda t: _paired_claim(t, "time_s", False)),
    Claim("ppc_slower", "only three of the ten participants took more time to cut the wires "
          "with PPC than BPSC.", lambda t: _count(t, "time_s", A, B, 3)),
    Claim("last_participant", "The last participant from table 1 took 103.75 seconds (1 "
          "minute 43 seconds) with the PPC strategy while taking 447.25 seconds (7 minutes 47 "
          "seconds) for BPSC while only being able to cut 2 wires.", _last_participant),
    Claim("ppc_outlier", "It could be argued that the average for PPC strategy is high because "
          "one participant from took particularly long for the experiment, and was only able "
          "cut one wire", _unverifiable_wire),
    Claim("bpsc_outlier", "participant 10's time for BPSC also pulls up the average time for "
          "BPSC significantly.", _p10),
    Claim("bpsc_time_interval", "A confidence level of 90.0% suggests that the average of the "
          "BPSC for reruns of the experiments with other random populations would fall between "
          "103.58 < μ < 229.27 seconds for 90% of the new cases.",
          lambda t: _prediction_coverage(t, "time_s", B, "9.5")),
)


def check_claims(table: StudyTable) -> list[dict[str, str]]:
    """Each claim of §9.2 with its status (:data:`STATUSES`) and what the data show."""
    out = []
    for c in CLAIMS:
        status, observed = c.check(table)
        out.append({"id": c.id, "quote": c.quote, "status": status, "observed": observed})
    return out
