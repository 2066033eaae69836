"""``modelctl strategies``: the command strategies installed (entry-point group
``modelctl.strategies``), with the module that provides each, its package and description.

Exit 0 when every listed strategy loads, 1 when one fails to import (listed with the
reason), 2 on bad input.
"""

from __future__ import annotations

import argparse

from modelctl.cli._common import print_json


def register(sub: argparse._SubParsersAction) -> None:
    p = sub.add_parser("strategies", help="list the installed command strategies",
                       description=__doc__)
    p.add_argument("--json", action="store_true", help="print one JSON object")
    p.set_defaults(run=run)


def run(args: argparse.Namespace) -> int:
    from strategies.registry import GROUP, info

    found = info()
    if args.json:
        print_json({"group": GROUP, "strategies": [s.as_dict() for s in found]})
    elif not found:
        print(f"no strategies installed (entry-point group {GROUP}); reinstall modelctl")
    else:
        width = max(len(s.name) for s in found)
        for s in found:
            text = s.description if not s.error else f"CANNOT LOAD: {s.error}"
            print(f"{s.name:<{width}}  {s.target}  [{s.package}]")
            print(f"{'':<{width}}  {text}")
    return 1 if any(s.error for s in found) else 0
