"""The report of ``modelctl stats``: every figure as one dict (the ``--json`` keys,
documented in docs/experiment.md) and its text rendering (Tables 9.2-9.5 and beyond).
"""

from __future__ import annotations

import math
from collections.abc import Callable
from itertools import combinations

import numpy as np
from scipy import stats

from modelctl.experiment import power, thesis
from modelctl.experiment.describe import summarize, t_value
from modelctl.experiment.paired import Paired, compare, describe_effect
from modelctl.experiment.table import StudyTable

#: Significance level and power of the "what n participants can show" figures.
ALPHA, POWER = 0.05, 0.8
#: Measures compared with mean-based tests too (the interventions: counts in the hundreds
#: per trial); the others (score, wires) are ordinal.
INTERVAL_MEASURES = ("time_s", "safety_interventions")
#: Measures given a paired comparison, in report order.
PAIRED_MEASURES = ("time_s", "score", "wires_cut", "safety_interventions")
LABELS = {"time_s": "time (s)", "score": "score", "wires_cut": "wires cut",
          "wrong_wires": "wrong wires", "stations_forfeited": "stations forfeited",
          "safety_interventions": "safety interventions"}


def build(table: StudyTable, level: float = 0.9, convention: str = "two-sided",
          with_thesis: bool = False) -> dict[str, object]:
    """Every figure of the report, with stable keys."""
    notes: list[str] = []
    descriptive: dict[str, dict[str, object]] = {}
    for s in table.strategies:
        descriptive[s] = {}
        for m in table.measures():
            x = table.column(m, s)
            descriptive[s][m] = (summarize(x, level, convention).as_dict()
                                 if np.isfinite(x).any() else None)
    if "score" in table.values:
        missing = sum(int(np.isnan(table.column("score", s)).sum()) for s in table.strategies)
        if missing:
            notes.append(f"{missing} trial(s) have no score yet: score figures use the scored "
                         "trials only (modelctl study score FILE ID STRATEGY SCORE)")
        notes.append("the score is ordinal (1-5): its mean, sd and interval are given to "
                     "compare with the thesis; the median and the Wilcoxon and sign tests are "
                     "the fitting summaries")
    elif table.format == "study":
        notes.append("no trial is scored yet: summarised for time and wires only "
                     "(modelctl study score FILE ID STRATEGY SCORE)")
    incomplete = [p for i, p in enumerate(table.participants)
                  if any(np.isnan(table.column("time_s", s)[i]) for s in table.strategies)]
    if incomplete:
        notes.append(f"participant(s) {', '.join(incomplete)} lack a trial of some strategy: "
                     "paired comparisons use the complete pairs only")
    if convention == "thesis":
        n = len(table.participants)
        t = t_value(level, n - 1, "thesis")
        notes.append(f"convention 'thesis': t = t_{{{level:g}, {n - 1}}} rounded to two decimals"
                     f" = {t:.2f}, a one-sided quantile: the intervals are two-sided "
                     f"{2 * stats.t.cdf(t, n - 1) - 1:.1%} intervals, not {level:.1%}")
    paired = []
    for a, b in combinations(table.strategies, 2):
        for m in PAIRED_MEASURES:
            if m not in table.values:
                continue
            res = compare(m, a, b, table.participants, table.column(m, a), table.column(m, b),
                          level=level, convention=convention,
                          ordinal=m not in INTERVAL_MEASURES)
            if res is None:
                notes.append(f"{m}: fewer than two complete {a}/{b} pairs, no paired test")
                continue
            entry = res.as_dict()
            entry["power"] = _power(res)
            paired.append(entry)
    design = _design(table)
    if design is not None and design["counterbalanced"] is False:
        first = next(iter(design["orders"]))
        notes.append(f"every participant ran the strategies in the order {first}: order and "
                     "strategy are confounded (no order effect can be told apart)")
    out: dict[str, object] = {
        "source": table.source, "format": table.format,
        "participants": list(table.participants), "strategies": list(table.strategies),
        "measures": list(table.measures()), "level": level, "convention": convention,
        "alpha": ALPHA, "power_target": POWER,
        "descriptive": descriptive, "paired": paired, "design": design, "notes": notes,
        "thesis": _thesis(table) if with_thesis else None,
    }
    return _clean(out)


def _power(res: Paired) -> dict[str, object]:
    n = len(res.differences)
    out: dict[str, object] = {"n_pairs": n}
    if res.cohen_dz is not None and res.sd_difference is not None:
        dz = float(res.cohen_dz)
        min_dz = power.min_detectable_dz(n, ALPHA, POWER)
        out |= {"min_detectable_dz": min_dz,
                "min_detectable_difference": min_dz * res.sd_difference,
                "observed_dz": dz, "power_at_observed_dz": power.paired_t_power(dz, n, ALPHA),
                "pairs_needed_for_observed_dz": power.pairs_needed(dz, ALPHA, POWER)}
    out |= {"sign_test_min_agreeing": power.sign_test_min_agreeing(n, ALPHA),
            "sign_test_min_share": power.sign_test_min_share(n, ALPHA, POWER),
            "wilcoxon_smallest_p": float(2.0 / 2.0 ** n)}
    return out


def _design(table: StudyTable) -> dict[str, object] | None:
    if not table.orders:
        return None
    counts: dict[str, int] = {}
    for seq in table.orders.values():
        key = ",".join(seq)
        counts[key] = counts.get(key, 0) + 1
    complete = [seq for seq in table.orders.values() if len(seq) == len(table.strategies)]
    balanced = len(set(complete)) > 1 if len(complete) >= 2 else None   # None: too few
    return {"orders": counts, "counterbalanced": balanced}


def _thesis(table: StudyTable) -> dict[str, object]:
    cells = thesis.check_tables(table)
    implied = thesis.implied_t(table)
    intervals = [c for c in cells if c.thesis_convention is not None]
    return {"level": thesis.STATED_LEVEL,
            "tables": [c.as_dict() for c in cells],
            "mismatches": sum(not c.matches for c in cells),
            "implied_t": implied.as_dict(),
            "thesis_convention_reproduces_intervals": all(c.matches_thesis_convention
                                                         for c in intervals),
            "claims": thesis.check_claims(table)}


def _clean(obj: object) -> object:
    """JSON-safe: numpy scalars to Python, NaN/inf to None."""
    if isinstance(obj, dict):
        return {str(k): _clean(v) for k, v in obj.items()}
    if isinstance(obj, list | tuple):
        return [_clean(v) for v in obj]
    if isinstance(obj, np.generic):
        obj = obj.item()
    if isinstance(obj, float) and not math.isfinite(obj):
        return None
    return obj


# ------------------------------------------------------------------------ text ----

def _f(value: object, decimals: int = 4) -> str:
    return "-" if value is None else f"{value:.{decimals}f}"


def _modes(d: dict[str, object]) -> str:
    modes = d["mode"]
    return ", ".join(f"{v:g}" for v in modes) if modes else "none"  # type: ignore[union-attr]


def render(rep: dict[str, object]) -> str:
    """The report as text: the thesis's tables, the paired comparison, the checks."""
    lines: list[str] = []
    add = lines.append
    strategies: list[str] = rep["strategies"]  # type: ignore[assignment]
    desc: dict = rep["descriptive"]  # type: ignore[assignment]
    level, conv = rep["level"], rep["convention"]
    n = len(rep["participants"])  # type: ignore[arg-type]
    add(f"modelctl stats: {rep['source']} ({rep['format']} table): {n} participants, "
        f"strategies {', '.join(strategies)}")
    add(f"intervals: {conv} at {level:.1%}, Student's t with n - 1 degrees of freedom")
    width = max(12, *(len(s) + 2 for s in strategies))
    titles = {"time_s": "Time quantities (s) (cf. thesis Table 9.2)",
              "score": "Score quantities (cf. thesis Table 9.3)"}
    for m in rep["measures"]:  # type: ignore[union-attr]
        add("")
        add(titles.get(m, f"{LABELS[m].capitalize()} quantities"))
        add(f"{'quantity':<20}" + "".join(f"{s.upper():>{width}}" for s in strategies))
        rows = (("N", lambda d: str(d["n"])), ("Average", lambda d: _f(d["mean"])),
                ("Standard Deviation", lambda d: _f(d["sd"])),
                ("Median", lambda d: _f(d["median"], 2)), ("Mode", _modes))
        for name, fn in rows:
            add(f"{name:<20}" + "".join(
                f"{'-' if desc[s][m] is None else fn(desc[s][m]):>{width}}" for s in strategies))
    for i, s in enumerate(strategies):
        shown = [m for m in rep["measures"]  # type: ignore[union-attr]
                 if desc[s][m] is not None and desc[s][m]["ci"] is not None]
        if not shown:
            continue
        add("")
        add(f"Confidence intervals of the mean for {s.upper()}"
            + (f" (cf. thesis Table {9.4 + 0.1 * i:.1f})" if i < 2 else ""))
        for m in shown:
            ci = desc[s][m]["ci"]
            add(f"  {level:.1%}  {LABELS[m]:<22} {ci['lower']:.2f} < μ < {ci['upper']:.2f}"
                f"   (t = {ci['t']:.4f}, df {ci['df']}, two-sided coverage {ci['coverage']:.1%})")
    for p in rep["paired"]:  # type: ignore[union-attr]
        add("")
        _render_paired(p, add, level)  # type: ignore[arg-type]
    if rep["thesis"] is not None:
        add("")
        _render_thesis(rep["thesis"], add)  # type: ignore[arg-type]
    if rep["notes"]:
        add("")
        add("Notes")
        for note in rep["notes"]:  # type: ignore[union-attr]
            add(f"  - {note}")
    return "\n".join(lines) + "\n"


def _render_paired(p: dict, add: Callable[[str], None], level: float) -> None:
    a, b, m = p["a"].upper(), p["b"].upper(), p["measure"]
    w, pw = p["wilcoxon"], p["power"]
    add(f"Paired comparison, {LABELS[m]}: {a} - {b} over {pw['n_pairs']} participants")
    add(f"  {a} higher for {p['a_higher']}, {b} higher for {p['b_higher']}, equal for "
        f"{p['equal']}; median difference {p['median_difference']:+g}")
    if p["mean_difference"] is not None:
        ci = p["ci"]
        add(f"  mean difference {p['mean_difference']:+.2f} (sd {p['sd_difference']:.2f}), "
            f"{level:.1%} interval {ci['lower']:.2f} .. {ci['upper']:.2f}")
        if p["t"] is not None:
            add(f"  paired t-test: t({p['df']}) = {p['t']:.3f}, p = {p['t_test_p']:.3f}; "
                f"Cohen's d_z = {p['cohen_dz']:+.2f}")
    r = w["rank_biserial"]
    add(f"  Wilcoxon signed-rank: W = {w['statistic']:g} (W+ {w['w_plus']:g}, W- "
        f"{w['w_minus']:g}, {w['n_nonzero']} nonzero), p = {w['p']:.3f} ({w['method']}); "
        f"rank-biserial r = " + ("-" if r is None else f"{r:+.2f} ({describe_effect(r)})"))
    if p["sign_test_p"] is not None:
        add(f"  sign test: p = {p['sign_test_p']:.3f}")
    n = pw["n_pairs"]
    add(f"  what {n} participants can show (two-sided alpha {ALPHA:g}, power {POWER:.0%}):")
    if "min_detectable_dz" in pw:
        needed = pw["pairs_needed_for_observed_dz"]
        unit = " s" if m == "time_s" else ""
        add(f"    the paired t-test detects |d_z| >= {pw['min_detectable_dz']:.2f}, a mean "
            f"difference of about {pw['min_detectable_difference']:.1f}{unit} at this spread; the "
            f"observed d_z {pw['observed_dz']:+.2f} has power {pw['power_at_observed_dz']:.0%}"
            + (f" and would need {needed} participants" if needed else ""))
    k, share = pw["sign_test_min_agreeing"], pw["sign_test_min_share"]
    if k is None:
        add(f"    the sign test cannot reach p <= {ALPHA:g} with {n} pairs")
    else:
        add(f"    the sign test needs {k} of {n} to agree; it detects a preference with "
            f"{POWER:.0%} power only if {share:.0%} of people share it; the exact Wilcoxon test "
            f"cannot go below p = {pw['wilcoxon_smallest_p']:.4f}")


def _render_thesis(th: dict, add: Callable[[str], None]) -> None:
    add(f"Thesis check: Tables 9.2-9.5 recomputed from Table 9.1 (stated level "
        f"{th['level']:.1%}): {th['mismatches']} of {len(th['tables'])} printed numbers "
        "disagree")
    names = {"mean": "Average", "sd": "Standard Deviation", "mode": "Mode",
             "ci_lower": "interval lower", "ci_upper": "interval upper"}
    for c in th["tables"]:
        head = (f"  {'ok' if c['matches'] else 'MISMATCH':<8} Table {c['table']} "
                f"{names[c['quantity']]} {c['measure']} {c['strategy'].upper()}: printed "
                f"{c['printed']}, computed {_f(c['computed'], max(c['decimals'], 4))}")
        if c["thesis_convention"] is not None:
            head += (f" (thesis convention {c['thesis_convention']:.{c['decimals']}f}"
                     f"{' = printed' if c['matches_thesis_convention'] else ''})")
        add(head)
        if c["reason"]:
            add(f"           reason: {c['reason']}")
    t = th["implied_t"]
    add(f"  t used by the thesis: the printed bounds need t in [{t['lower']:.5f}, "
        f"{t['upper']:.5f}]: t = {t['thesis_t']:.2f}, i.e. t_{{0.9, {t['df']}}} = "
        f"{t['one_sided_t']:.4f} (one-sided 90 %) rounded to two decimals, a two-sided "
        f"{t['two_sided_coverage'][0]:.1%} interval; a two-sided 90 % interval needs "
        f"t = {t['two_sided_t']:.4f}; --convention thesis reproduces "
        + ("every printed interval" if th["thesis_convention_reproduces_intervals"]
           else "not every printed interval"))
    add("  Claims of §9.2:")
    for c in th["claims"]:
        add(f"  {c['status'].upper():<12} \"{c['quote']}\"")
        add(f"               {c['observed']}")
