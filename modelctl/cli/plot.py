"""``modelctl plot``: a PNG of a study file, beside it.

Time and wires cut per participant and strategy, with the paired differences (mean and
interval for time, median for counts; the paired tests in the titles). The PNG has the
input's name with ``.png`` unless --out is given.
"""

from __future__ import annotations

import argparse
from pathlib import Path

from modelctl.experiment.plots import plot_path


def register(sub: argparse._SubParsersAction) -> None:
    p = sub.add_parser("plot", help="plot a study file (PNG beside it)", description=__doc__)
    p.add_argument("file", type=Path, metavar="STUDY_FILE",
                   help="a study file or a per-participant table (CSV)")
    p.add_argument("--out", type=Path, default=None, metavar="PNG",
                   help="where to write the PNG (default: beside the input)")
    p.set_defaults(run=run)


def run(args: argparse.Namespace) -> int:
    out = plot_path(args.file, args.out)
    print(f"wrote {out}")
    return 0
