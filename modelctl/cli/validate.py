"""``modelctl validate``: the thesis's closed forms against the URDF models.

Exit 0 when every figure is below 1e-9, 1 when one is not (naming it), 2 on bad input.
"""

from __future__ import annotations

import argparse
import sys

import numpy as np

from modelctl.cli._common import add_urdf_argument, fmt, positive_int, print_json
from modelctl.config import load_config
from modelctl.kinematics.crossval import TOLERANCE, Report, validate_omni, validate_schunk
from modelctl.model import RobotModel
from modelctl.resources import ARM_URDF, OMNI_URDF, shipped_urdf


def register(sub: argparse._SubParsersAction) -> None:
    p = sub.add_parser("validate", help="cross-validate analytic and model kinematics",
                       description=__doc__)
    add_urdf_argument(p, ARM_URDF)
    add_urdf_argument(p, OMNI_URDF, flag="--omni-urdf", what="the Omni master")
    p.add_argument("--samples", type=positive_int, default=10000, metavar="N",
                   help="configurations drawn inside the joint limits (default 10000)")
    p.add_argument("--seed", type=int, default=0, metavar="S", help="random seed (default 0)")
    p.add_argument("--json", action="store_true", help="print one JSON object")
    p.set_defaults(run=run)


def _load(path, default: str) -> tuple[RobotModel, object]:
    urdf = path if path is not None else shipped_urdf(default)
    model = RobotModel.from_urdf(urdf)
    return model, load_config(urdf, required=True)


def run(args: argparse.Namespace) -> int:
    arm, arm_cfg = _load(args.urdf, ARM_URDF)
    master, master_cfg = _load(args.omni_urdf, OMNI_URDF)
    rng = np.random.default_rng(args.seed)
    reports: list[Report] = [
        validate_schunk(arm, arm_cfg, arm.sample(rng, args.samples)),
        validate_omni(master, master_cfg, master.sample(rng, args.samples)),
    ]
    failed = [f"{r.device}.{name}" for r in reports for name in r.failed]
    ok = not failed
    if args.json:
        print_json({"samples": args.samples, "seed": args.seed, "tolerance": TOLERANCE,
                    "ok": ok, **{r.device: r.as_dict() for r in reports}, "failed": failed})
    else:
        print(f"modelctl validate: {args.samples} configurations inside the joint limits "
              f"(seed {args.seed}), tolerance {TOLERANCE:g}")
        for r in reports:
            print(f"{r.device}: {r.urdf}")
            for name, value in r.errors.items():
                print(f"  {name:<28} {fmt(value)}  {'ok' if value < TOLERANCE else 'FAILED'}")
            for name, value in r.notes.items():
                print(f"  {name:<28} {value}")
        print("all checks passed" if ok else f"FAILED: {', '.join(failed)}")
    if not ok and not args.json:
        print(f"modelctl validate: above {TOLERANCE:g}: {', '.join(failed)}", file=sys.stderr)
    return 0 if ok else 1
