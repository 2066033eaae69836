"""``modelctl teleop``: the main job, a teleoperation session (thesis Figure 5.1).

With no arguments: the scripted operator cuts the three red wires of the shipped scene with
``ppc`` on the simulated PowerCube arm (python-can virtual bus) and the shipped URDF, in
simulated time. A progress line while it runs; at the end a summary table and a run
folder (``runs/<date>-<strategy>-seed<N>/``: ``cycles.csv``, ``events.json``,
``summary.json``). Exit 0 when the session ended without a halt and without an unsafe
command, 1 otherwise (the reason is printed), 2 on bad input.
"""

from __future__ import annotations

import argparse
import contextlib
import math
import sys
import time
from pathlib import Path
from typing import Any

from modelctl.cli._common import add_urdf_argument, finite_float, print_json
from modelctl.loop.session import SessionOptions, build_session
from modelctl.loop.teleop import TeleopLoop
from modelctl.resources import ARM_URDF


def register(sub: argparse._SubParsersAction) -> None:
    p = sub.add_parser("teleop", help="run a teleoperation session (the main job)",
                       description=__doc__)
    add_urdf_argument(p, ARM_URDF)
    p.add_argument("--strategy", default="ppc",
                   help="command strategy plugin (see 'modelctl strategies'; default ppc)")
    p.add_argument("--master", default="scripted",
                   help="scripted (default: the simulated operator), sim, omni, replay:FILE")
    p.add_argument("--arm", default="sim",
                   help="sim (default: the simulated PowerCube arm) or the real arm's init "
                   "string, e.g. SOCKETCAN:can0,1000 or PCAN:0,1000")
    p.add_argument("--scene", type=Path, default=None, metavar="PATH",
                   help="scene file (default: <urdf stem>.scene.toml beside the URDF)")
    p.add_argument("--no-scene", action="store_true", help="no stations (free motion)")
    p.add_argument("--qp", action=argparse.BooleanOptionalAction, default=None,
                   help="project unsafe commands (default: [guard] qp of the configuration)")
    p.add_argument("--solver", default=None, help="QP solver (default: [guard] solver)")
    p.add_argument("--rate", type=finite_float, default=None, metavar="HZ",
                   help="loop rate (default: [loop] rate_hz, 100 Hz)")
    p.add_argument("--duration", type=finite_float, default=None, metavar="S",
                   help="stop after S s of loop time (default: when the task is done; "
                   "600 s for the scripted operator)")
    p.add_argument("--seed", type=int, default=0, help="the scripted operator's seed")
    p.add_argument("--realtime", action="store_true",
                   help="pace a simulated session at wall-clock speed")
    p.add_argument("--runs", type=Path, default=Path("runs"), metavar="DIR",
                   help="folder of the run folders (default: runs)")
    p.add_argument("--no-log", action="store_true", help="write no run folder")
    p.add_argument("--quiet", action="store_true", help="no progress line")
    p.add_argument("--json", action="store_true", help="print the summary as JSON")
    p.add_argument("--view", action="store_true",
                   help="show the session live in the browser (read-only 3D view)")
    p.add_argument("--host", default=None, metavar="ADDR",
                   help="address the view listens on (default 127.0.0.1; any other lets "
                   "anyone on that network watch)")
    p.add_argument("--port", type=int, default=None, metavar="N",
                   help="port of the view (default 8080)")
    p.set_defaults(run=run)


def _options(args: argparse.Namespace) -> SessionOptions:
    duration = args.duration
    if duration is None and args.master == "scripted":
        duration = 600.0
    if duration is not None and duration <= 0:
        raise_bad("--duration must be a positive number of seconds")
    return SessionOptions(urdf=args.urdf, strategy=args.strategy, master=args.master,
                          arm=args.arm, scene=args.scene, no_scene=args.no_scene, qp=args.qp,
                          solver=args.solver, rate_hz=args.rate, duration=duration,
                          seed=args.seed, realtime=args.realtime,
                          run_dir=None if args.no_log else args.runs)


def raise_bad(message: str) -> None:
    from modelctl.errors import InputError

    raise InputError(message)


class Progress:
    """A live line on stderr: time, wires cut, cycles, held/rejected commands."""

    def __init__(self, stream: Any = sys.stderr, every: float = 0.25) -> None:
        self.stream = stream
        self.tty = bool(getattr(stream, "isatty", lambda: False)())
        # a terminal gets a line rewritten in place; a log file a line every few seconds
        self.every = every if self.tty else 5.0
        self._next = 0.0
        self.shown = False

    def __call__(self, loop: TeleopLoop) -> None:
        now = time.perf_counter()
        if now < self._next:
            return
        self._next = now + self.every
        self.stream.write(("\r" if self.tty else "") + self.line(loop)
                          + ("" if self.tty else "\n"))
        self.stream.flush()
        self.shown = True

    @staticmethod
    def line(loop: TeleopLoop) -> str:
        c = loop.status_counts
        held = sum(v for k, v in c.items() if k.startswith("held"))
        rejected = sum(v for k, v in c.items() if k.startswith("rejected"))
        task = loop.p.task
        wires = f"{task.wires_cut}/{len(task.scene.stations)}" if task is not None else "-"
        return (f"t {loop.t:7.2f} s  wires {wires}  cycles {loop.cycles:7d}  "
                f"projected {c.get('projected', 0):5d}  rejected {rejected:5d}  "
                f"held {held:5d}  {loop.status:<24}")

    def end(self) -> None:
        if self.shown and self.tty:
            self.stream.write("\n")
            self.stream.flush()


def format_summary(s: dict[str, Any], run_dir: Path | None) -> str:
    def us(d: dict[str, Any]) -> str:
        if d["median"] is None:
            return "-"
        return f"median {d['median']:.0f} µs, p99 {d['p99']:.0f} µs, max {d['max']:.0f} µs"

    def m(x: float | None) -> str:
        return "-" if x is None or not math.isfinite(x) else f"{x * 1000:.1f} mm"

    rows = [
        ("cycles", f"{s['cycles']} at {s['rate_hz']:g} Hz ({s['duration_s']:.2f} s of loop "
                   f"time, {s['wall_s']:.1f} s wall)"),
        ("wires cut", f"{s['wires_cut']} red, {s['wrong_wires_cut']} wrong (black), "
                      f"{s['stations_lost']} stations lost, {s['cuts']} cuts"),
        ("verdicts", ", ".join(f"{k} {v}" for k, v in s["status_counts"].items())),
        ("unsafe commands", "-" if s["unsafe_commands"] is None else
         f"{s['unsafe_commands']} (bus monitor, {s['commands_judged_by_monitor']} judged)"),
        ("table clearance", m(s["min_table_clearance_m"]) + " (smallest, exact geometry)"),
        ("self distance", m(s["min_self_distance_m"]) + " (smallest, non-neighbouring links)"),
        ("station distance", m(s["min_obstacle_distance_m"])),
        ("cycle compute", us(s["cycle_compute_us"])),
        ("deadline misses", str(s["deadline_misses"])),
        ("end", s["end"] or "-"),
        ("halt", "-" if s["halt"] is None else s["halt"]["message"]),
    ]
    if run_dir is not None:
        rows.append(("run folder", str(run_dir)))
    width = max(len(k) for k, _ in rows)
    return "\n".join(f"{k:<{width}}  {v}" for k, v in rows)


def run(args: argparse.Namespace) -> int:
    opts = _options(args)
    if not args.view and (args.host is not None or args.port is not None):
        raise_bad("--host and --port belong to --view; add --view")
    with build_session(opts) as session, contextlib.ExitStack() as stack:
        watchers: list[Any] = []
        view = None
        if args.view:
            from modelctl.view.live import LiveView
            from modelctl.view.server import DEFAULT_HOST, DEFAULT_PORT

            view = stack.enter_context(LiveView.start(
                session, args.host or DEFAULT_HOST,
                DEFAULT_PORT if args.port is None else args.port))
            print(f"modelctl teleop: live view at {view.url}", file=sys.stderr, flush=True)
            watchers.append(view.feed)
        progress = None
        if not args.quiet and not args.json:
            progress = Progress()
            watchers.append(progress)
        session.loop.p.watchers = tuple(watchers)
        try:
            summary = session.run()
        finally:
            if progress is not None:
                progress.end()
            if view is not None:
                view.feed.publish(session.loop)
        if view is not None and sys.stdin.isatty():
            print(f"modelctl teleop: the view shows the end of the session at {view.url}; "
                  "press Enter to close it", file=sys.stderr, flush=True)
            with contextlib.suppress(EOFError, KeyboardInterrupt):
                input()
    if args.json:
        out = dict(summary)
        out["run_dir"] = str(session.run_dir) if session.run_dir else None
        print_json(out)
    else:
        print(format_summary(summary, session.run_dir))
    if summary["halt"] is not None:
        print(f"modelctl teleop: halted: {summary['halt']['message']}", file=sys.stderr)
        return 1
    if summary["unsafe_commands"]:
        return 1
    return 0
