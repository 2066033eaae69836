"""``modelctl monitor``: the independent bus monitor, stand-alone beside the loop.

Listens on ``--interface``/``--channel`` (any python-can interface: ``socketcan`` ``can0``
on the real arm, ``virtual`` in-process), rebuilds every commanded configuration of the
modules ``--joint-ids`` and judges it with the exact collision geometry of the URDF, the
table of its configuration (``[table] height``) and the joint and velocity limits. On a
violation it broadcasts HALT (unless ``--no-halt``) and prints one line. At the end
(Ctrl-C or ``--duration``) it prints a summary. Exit 0 when no unsafe command was seen, 1
when one was, 2 on bad input (a bad interface or channel is one line).
"""

from __future__ import annotations

import argparse
import threading
from typing import Any

from modelctl.cli._common import add_urdf_argument, finite_float, print_json
from modelctl.errors import InputError
from modelctl.resources import ARM_URDF, shipped_urdf


def register(sub: argparse._SubParsersAction) -> None:
    p = sub.add_parser("monitor", help="listen on the CAN bus and halt unsafe commands",
                       description=__doc__)
    p.add_argument("--interface", required=True,
                   help="python-can interface: socketcan, pcan, virtual, ...")
    p.add_argument("--channel", required=True, help="python-can channel, e.g. can0")
    p.add_argument("--bitrate", type=int, default=None, metavar="KBIT",
                   help="bit rate in kbit/s (125, 250, 500, 1000) for interfaces that set it; "
                   "SocketCAN takes it from 'ip link'")
    add_urdf_argument(p, ARM_URDF)
    p.add_argument("--joint-ids", type=int, nargs="+", default=None, metavar="ID",
                   help="module id of each model joint, in URDF order (default 1 … nv)")
    p.add_argument("--no-halt", action="store_true",
                   help="report violations but do not broadcast HALT")
    p.add_argument("--tolerance", type=finite_float, default=0.0, metavar="M",
                   help="geometry closer than this (m) is a violation (default 0: touching)")
    p.add_argument("--duration", type=finite_float, default=None, metavar="S",
                   help="stop after this many seconds (default: until Ctrl-C)")
    p.add_argument("--json", action="store_true", help="print the summary as one JSON object")
    p.set_defaults(run=run)


def _line(v: Any) -> str:
    q = " ".join(f"{a:.4f}" for a in v.configuration)
    return f"UNSAFE t={v.time:.4f}: {v.reason} (q = {q})"


def run(args: argparse.Namespace) -> int:
    from hardware.powercube.initstring import bus_config, open_bus
    from modelctl.config import load_config
    from modelctl.model import RobotModel
    from modelctl.monitor import BusMonitor

    if args.duration is not None and args.duration < 0:
        raise InputError(f"--duration {args.duration} must be >= 0 s")
    if args.tolerance < 0:
        raise InputError(f"--tolerance {args.tolerance} must be >= 0 m")
    if args.bitrate is not None and args.bitrate not in (125, 250, 500, 1000):
        raise InputError(f"--bitrate {args.bitrate} kbit/s: use 125, 250, 500 or 1000")
    urdf = args.urdf if args.urdf is not None else shipped_urdf(ARM_URDF)
    model = RobotModel.from_urdf(urdf)
    ids = tuple(args.joint_ids) if args.joint_ids else tuple(range(1, model.nv + 1))
    if len(ids) != model.nv:
        raise InputError(f"--joint-ids gives {len(ids)} module ids but {model.name} has "
                         f"{model.nv} joints ({', '.join(model.joint_names)}); give one each")
    if any(not 1 <= j <= 31 for j in ids) or len(set(ids)) != len(ids):
        raise InputError(f"--joint-ids {list(ids)}: module ids must be distinct, 1 … 31")
    safety = load_config(urdf).safety
    table = safety.table.height if safety is not None and safety.table is not None else 0.0
    spec: dict[str, Any] = {"interface": args.interface, "channel": args.channel}
    if args.bitrate is not None:
        spec["bitrate"] = args.bitrate * 1000
    bus = open_bus(bus_config(spec))
    quiet = args.json
    try:
        monitor = BusMonitor(bus, model, joint_ids=ids, table_height=table,
                             halt_on_violation=not args.no_halt,
                             contact_tolerance=args.tolerance,
                             on_violation=None if quiet else lambda v: print(_line(v),
                                                                             flush=True))
        if not quiet:
            print(f"monitoring {args.interface} {args.channel}: modules {list(ids)} as "
                  f"{', '.join(model.joint_names)}; table at z = {table} m; "
                  f"{'report only' if args.no_halt else 'HALT on violation'}", flush=True)
        stop = threading.Event()
        if args.duration is not None:
            timer = threading.Timer(args.duration, stop.set)
            timer.daemon = True
            timer.start()
        try:
            monitor.run(stop)
        except KeyboardInterrupt:
            pass
        finally:
            stop.set()
    finally:
        bus.shutdown()
    summary = monitor.summary()
    if quiet:
        print_json(summary)
    else:
        print(_summary_text(summary))
    return 1 if monitor.unsafe_commands else 0


def _summary_text(s: dict[str, Any]) -> str:
    def dist(key: str, pair: str) -> str:
        v = s[key]
        return "-" if v is None else f"{v * 1000:.1f} mm ({s[pair]})"

    lines = [f"frames {s['frames']}, commands {s['commands']}, judged {s['commands_judged']}, "
             f"unsafe {s['unsafe_commands']}, halts sent {s['halts_sent']}, "
             f"incomplete {s['incomplete']}, ignored while halted {s['ignored_while_halted']}",
             f"min table clearance {dist('min_table_clearance_m', 'min_table_pair')}",
             f"min self distance {dist('min_self_distance_m', 'min_self_pair')}",
             f"min obstacle distance {dist('min_obstacle_distance_m', 'min_obstacle_pair')}"]
    return "\n".join(lines)

