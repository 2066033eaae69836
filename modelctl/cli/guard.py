"""``modelctl guard``: what the safety guard does with one command.

Builds the guard of the configuration beside the URDF and filters one command ``--q``
reached from ``--from`` (default: the same configuration) in ``--dt`` seconds. Prints the
verdict, the deciding rule and part, every rule's margin and the configuration that would
be sent. Exit 0 when a safe configuration other than the held one is sent (accepted or
projected), 1 when the command is rejected or held, 2 on bad input.
"""

from __future__ import annotations

import argparse

from modelctl.cli._common import add_urdf_argument, finite_float, load_arm, print_json
from modelctl.resources import ARM_URDF


def register(sub: argparse._SubParsersAction) -> None:
    p = sub.add_parser("guard", help="run the safety guard on one command",
                       description=__doc__)
    add_urdf_argument(p, ARM_URDF)
    p.add_argument("--q", type=float, nargs="+", required=True, metavar="Q",
                   help="the commanded joint values (rad or m), in URDF order")
    p.add_argument("--from", dest="q_from", type=float, nargs="+", metavar="Q",
                   help="the previous safe configuration (default: --q itself)")
    p.add_argument("--dt", type=finite_float, default=0.01,
                   help="cycle time in s (default 0.01)")
    p.add_argument("--qp", action=argparse.BooleanOptionalAction, default=None,
                   help="project unsafe commands (default: [guard] qp of the configuration)")
    p.add_argument("--solver", default=None, help="QP solver (default: [guard] solver)")
    p.add_argument("--json", action="store_true", help="print one JSON object")
    p.set_defaults(run=run)


def run(args: argparse.Namespace) -> int:
    import numpy as np

    from modelctl.safety.guard import SafetyGuard

    # the guard needs the table and the sphere model of the .toml beside the URDF
    # (`modelctl spheres fit` writes one for a URDF that has none)
    model, cfg = load_arm(args, ARM_URDF, required=True)
    guard = SafetyGuard.from_config(model, cfg, qp=args.qp, solver=args.solver)
    q = model.check_q(args.q, "--q")
    q_from = model.check_q(args.q_from, "--from") if args.q_from is not None else q
    out, verdict = guard.filter(q_from, q, args.dt)
    sent = np.array(out)
    if args.json:
        print_json({**verdict.as_dict(), "sent": sent.tolist(), "command": q.tolist(),
                    "from": q_from.tolist(), "dt": args.dt,
                    "qp": guard.projection is not None})
    else:
        print(f"verdict: {verdict.message}")
        for name, value in verdict.as_dict()["margins"].items():
            shown = "-" if value is None else f"{value: .5f}"
            print(f"  margin {name:<16} {shown}")
        print("sent: " + "  ".join(f"{v: .6f}" for v in sent))
    return 0 if verdict.ok else 1
