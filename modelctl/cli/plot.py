"""``modelctl plot``: PNG files of a study file or of a run folder, beside their input.

A study file (or per-participant table): time and wires cut per participant and strategy,
with the paired differences (mean and interval for time, median for counts; the paired
tests in the titles); the PNG has the input's name with ``.png`` unless --out is given.

A run folder (``runs/...`` with ``cycles.csv``, from ``modelctl teleop``): four PNG files in
the folder (or in the folder --out): trajectories.png (strategy, smoothed, sent and
measured joint positions), clearance.png (table, self-collision and station margins with
their threshold), verdicts.png (timeline of the guard's verdicts) and speed_function.png
(the BPSC speed function, thesis Figure 6.1).
"""

from __future__ import annotations

import argparse
from pathlib import Path


def register(sub: argparse._SubParsersAction) -> None:
    p = sub.add_parser("plot", help="plot a study file or a run folder (PNG beside it)",
                       description=__doc__)
    p.add_argument("file", type=Path, metavar="STUDY_FILE|RUN_DIR",
                   help="a study file, a per-participant table (CSV) or a run folder")
    p.add_argument("--out", type=Path, default=None, metavar="PNG|DIR",
                   help="where to write the PNG (a run folder: the folder of its PNG "
                   "files; default: beside the input)")
    p.set_defaults(run=run)


def run(args: argparse.Namespace) -> int:
    from modelctl.experiment.plots import plot_any

    for out in plot_any(args.file, args.out):
        print(f"wrote {out}")
    return 0
