"""``modelctl validate``: the thesis's closed forms against the URDF models.

An arm without a closed form ([analytic] in its .toml, or no .toml at all) is checked
against itself: its Jacobian against finite differences of its own forward kinematics.
Exit 0 when every figure is below its bound, 1 when one is not (naming it), 2 on bad input.
"""

from __future__ import annotations

import argparse
import sys
from typing import TYPE_CHECKING

from modelctl.cli._common import add_urdf_argument, fmt, load_arm, positive_int, print_json
from modelctl.resources import ARM_URDF, OMNI_URDF

if TYPE_CHECKING:
    from modelctl.kinematics.crossval import Report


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


def run(args: argparse.Namespace) -> int:
    import numpy as np

    from modelctl.kinematics.crossval import TOLERANCE, validate_omni, validate_schunk
    from modelctl.kinematics.selfcheck import validate_self

    arm, arm_cfg = load_arm(args, ARM_URDF)
    master, master_cfg = load_arm(args, OMNI_URDF, required=True, flag="omni_urdf")
    rng = np.random.default_rng(args.seed)
    if arm_cfg.analytic is None:
        # finite differences cost 2 nv FK calls per sample: a tenth of the samples suffice
        frame = arm_cfg.model.tool_frame or arm.end_link()
        arm_report = validate_self(arm, frame, arm.sample(rng, max(1, args.samples // 10)))
        if not args.json:
            print(f"note: {arm.urdf.path} has no closed form to compare with ([analytic] in "
                  "the .toml beside it); checking the model against its own finite "
                  "differences instead")
    else:
        arm_report = validate_schunk(arm, arm_cfg, arm.sample(rng, args.samples))
    reports: list[Report] = [
        arm_report,
        validate_omni(master, master_cfg, master.sample(rng, args.samples)),
    ]
    failed = [f"{r.device}.{name}" for r in reports for name in r.failed]
    ok = not failed
    if args.json:
        print_json({"samples": args.samples, "seed": args.seed, "tolerance": TOLERANCE,
                    "ok": ok, **{r.device: r.as_dict() for r in reports}, "failed": failed})
    else:
        print(f"modelctl validate: {args.samples} configurations inside the joint limits "
              f"(seed {args.seed}), tolerance {TOLERANCE:g} (finite differences "
              f"{reports[0].tolerance:g})")
        for r in reports:
            print(f"{r.device}: {r.urdf}")
            for name, value in r.errors.items():
                print(f"  {name:<28} {fmt(value)}  "
                      f"{'ok' if value < r.tolerance else 'FAILED'}")
            for name, value in r.notes.items():
                print(f"  {name:<28} {value}")
        print("all checks passed" if ok else f"FAILED: {', '.join(failed)}")
    if not ok and not args.json:
        print(f"modelctl validate: above the bound: {', '.join(failed)}", file=sys.stderr)
    return 0 if ok else 1
