"""``modelctl export RUN_DIR --mcap``: a run folder as an MCAP file (Foxglove opens it).

JSON-schema channels for the joints, the verdicts, the margins and the tip, the links'
poses as ``foxglove.FrameTransforms``, and the events (see :mod:`modelctl.export.mcap`).
``cycles.csv`` stays the primary log; the MCAP file is derived from it.
"""

from __future__ import annotations

import argparse
from pathlib import Path

from modelctl.cli._common import add_urdf_argument, print_json
from modelctl.resources import ARM_URDF


def register(sub: argparse._SubParsersAction) -> None:
    p = sub.add_parser("export", help="write a run folder as MCAP (for Foxglove)",
                       description=__doc__)
    p.add_argument("run_dir", type=Path, metavar="RUN_DIR",
                   help="a run folder of 'modelctl teleop'")
    p.add_argument("--mcap", action="store_true", required=True,
                   help="write MCAP (the only format so far)")
    p.add_argument("--out", type=Path, default=None, metavar="FILE",
                   help="output file (default: RUN_DIR/run.mcap)")
    add_urdf_argument(p, ARM_URDF)
    p.add_argument("--json", action="store_true", help="print the message counts as JSON")
    p.set_defaults(run=run)


def run(args: argparse.Namespace) -> int:
    from modelctl.errors import InputError
    from modelctl.export.mcap import export_mcap
    from modelctl.model import RobotModel
    from modelctl.resources import shipped_urdf
    from modelctl.view.record import RunRecord

    record = RunRecord.load(args.run_dir)
    model = RobotModel.from_urdf(args.urdf or shipped_urdf(ARM_URDF))
    out = args.out or (record.folder / "run.mcap")
    if out.suffix != ".mcap":
        raise InputError(f"--out {out}: give a file name ending in .mcap")
    if not out.parent.is_dir():
        raise InputError(f"--out {out}: the folder {out.parent} does not exist; create it first")
    counts = export_mcap(record, model, out)
    if args.json:
        print_json({"file": str(out), "cycles": record.cycles, "messages": counts})
    else:
        per = ", ".join(f"{k} {v}" for k, v in counts.items())
        print(f"{out}: {record.cycles} cycles; messages: {per}")
    return 0
