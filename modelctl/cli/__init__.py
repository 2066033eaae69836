"""The ``modelctl`` command line: thin parsing and formatting around the library.

Each sub-command lives in its own module of this package and exposes
``register(subparsers)``; the module names are listed in :data:`COMMANDS`. Bad input of any
kind ends in one line on stderr naming the problem and the fix, and exit code 2.

Building the parser is cheap: a sub-command module imports only the standard library and
light project modules at its top, and what its command needs (Pinocchio, the safety layer,
the loop, SciPy, ...) inside the function that runs it, so ``modelctl --help`` and
``modelctl fk`` do not pay for the others (tests/modelctl/cli/test_startup.py).
"""

from __future__ import annotations

import argparse
import importlib
import sys
from collections.abc import Sequence

from modelctl.errors import ModelctlError

#: Modules of this package that each add one or more sub-commands.
COMMANDS: tuple[str, ...] = ("validate", "kin", "guard", "verify_spheres", "spheres",
                               "sim_arm", "monitor", "strategies", "teleop", "arm", "stats",
                               "study", "plot", "experiment", "operator", "certs", "view",
                               "export")


class _Parser(argparse.ArgumentParser):
    """An ArgumentParser whose usage errors are one line and exit code 2."""

    def error(self, message: str) -> None:  # type: ignore[override]
        self.exit(2, f"{self.prog}: error: {message} (see '{self.prog} --help')\n")


def build_parser() -> argparse.ArgumentParser:
    parser = _Parser(prog="modelctl", description=__doc__.splitlines()[0])
    sub = parser.add_subparsers(dest="command", metavar="COMMAND", parser_class=_Parser)
    sub.required = True
    for name in COMMANDS:
        importlib.import_module(f"modelctl.cli.{name}").register(sub)
    return parser


def main(argv: Sequence[str] | None = None) -> int:
    parser = build_parser()
    args = parser.parse_args(argv)
    from modelctl.seams import DeviceError  # numpy: only once a command runs

    try:
        return int(args.run(args))
    except (ModelctlError, DeviceError) as exc:
        print(f"modelctl {args.command}: error: {exc}", file=sys.stderr)
        return 2
    except KeyboardInterrupt:
        print(f"modelctl {args.command}: interrupted", file=sys.stderr)
        return 130


if __name__ == "__main__":  # pragma: no cover
    sys.exit(main())
