"""``modelctl certs DIR``: a test certificate set for the networked session's mutual TLS.

Writes ``ca.pem``/``ca.key``, ``arm.pem``/``arm.key`` (named for ``--arm-host``, the
addresses the operator's station connects to) and ``operator.pem``/``operator.key`` with
``openssl``. Copy ``ca.pem`` and ``arm.*`` to the arm's machine, ``ca.pem`` and
``operator.*`` to the operator's (docs/network.md); keep ``ca.key`` on neither.
"""

from __future__ import annotations

import argparse
from pathlib import Path

from modelctl.cli._common import positive_int


def register(sub: argparse._SubParsersAction) -> None:
    p = sub.add_parser("certs", help="create a test certificate set for the network link",
                       description=__doc__)
    p.add_argument("dir", type=Path, metavar="DIR", help="folder to write (created)")
    p.add_argument("--arm-host", action="append", default=None, metavar="HOST",
                   help="an address or name of the arm's machine (repeat; default "
                   "127.0.0.1 and localhost)")
    p.add_argument("--identity", action="append", default=None, metavar="NAME",
                   help="a client certificate to make (repeat; default operator)")
    p.add_argument("--days", type=positive_int, default=365, help="validity (default 365)")
    p.add_argument("--force", action="store_true", help="overwrite an existing set")
    p.set_defaults(run=run)


def run(args: argparse.Namespace) -> int:
    from modelctl.net.certs import create_cert_set

    hosts = args.arm_host or ["127.0.0.1", "localhost"]
    files = create_cert_set(args.dir, hosts, ["arm", *(args.identity or ["operator"])],
                            days=args.days, overwrite=args.force)
    print(f"wrote {len(files)} files to {args.dir}: " + ", ".join(f.name for f in files))
    print(f"arm's station:      ca.pem arm.pem arm.key (names: {', '.join(hosts)})")
    print("operator's station: ca.pem operator.pem operator.key")
    return 0
