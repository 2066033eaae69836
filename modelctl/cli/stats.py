"""``modelctl stats``: the statistics of a study (thesis §9.2, Tables 9.2-9.5, and beyond).

Reads a per-participant table (the wide format of the shipped thesis Table 9.1) or a study
file (one row per trial), and prints, per strategy, mean, sample standard deviation, mode
and confidence intervals with Student's t at n - 1 degrees of freedom, then the paired
comparison of the strategies (paired t-test, Wilcoxon signed-rank, sign test, effect sizes,
what the number of participants can detect). Without FILE (or with --thesis) it uses the
shipped Table 9.1 and checks every printed number of Tables 9.2-9.5 and the claims of
§9.2 against it. Formats and --json keys: docs/experiment.md.
"""

from __future__ import annotations

import argparse
from pathlib import Path

from modelctl.cli._common import print_json
from modelctl.errors import InputError


def _level(text: str) -> float:
    from modelctl.experiment.describe import check_level

    try:
        value = float(text.rstrip("%")) / (100.0 if text.endswith("%") else 1.0)
        return check_level(value)
    except (ValueError, InputError):
        raise argparse.ArgumentTypeError(f"'{text}' is not a confidence level in [0.5, 1) "
                                         "(e.g. 0.9 or 90%)") from None


def _convention(text: str) -> str:
    # a type, not choices=: the conventions live beside the statistics (scipy), which only
    # a run of the command imports
    from modelctl.experiment.describe import CONVENTIONS

    if text not in CONVENTIONS:
        raise argparse.ArgumentTypeError(f"invalid choice: {text!r} (choose from "
                                         f"{', '.join(map(repr, CONVENTIONS))})")
    return text


def register(sub: argparse._SubParsersAction) -> None:
    p = sub.add_parser("stats", help="statistics of a study (thesis Tables 9.2-9.5 and more)",
                       description=__doc__)
    p.add_argument("file", nargs="?", type=Path, default=None, metavar="FILE",
                   help="a study file or a per-participant table (default: the shipped "
                   "thesis Table 9.1)")
    p.add_argument("--thesis", action="store_true",
                   help="use the shipped thesis Table 9.1 and check the thesis's tables")
    p.add_argument("--level", type=_level, default=0.9,
                   help="confidence level of the intervals (default 0.9)")
    p.add_argument("--convention", type=_convention, default="two-sided", metavar="NAME",
                   help="'two-sided' (default): t_{(1+L)/2, n-1}; 'thesis': t_{L, n-1} "
                   "rounded to two decimals, as the thesis's Tables 9.4-9.5")
    p.add_argument("--json", action="store_true", help="print one JSON object")
    p.set_defaults(run=run)


def run(args: argparse.Namespace) -> int:
    from modelctl.experiment import report
    from modelctl.experiment.table import load_table, thesis_table

    if args.thesis and args.file is not None:
        raise InputError("give either FILE or --thesis, not both")
    use_thesis = args.file is None
    table = thesis_table() if use_thesis else load_table(args.file)
    rep = report.build(table, level=args.level, convention=args.convention,
                       with_thesis=use_thesis)
    if args.json:
        print_json(rep)
    else:
        print(report.render(rep), end="")
    return 0
