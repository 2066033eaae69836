"""``modelctl teleop``: the main job, a teleoperation session (thesis Figure 5.1).

With no arguments: the scripted operator cuts the three red wires of the shipped scene with
``ppc`` on the simulated PowerCube arm (python-can virtual bus) and the shipped URDF, in
simulated time. A progress line while it runs; at the end a summary table and a run
folder (``runs/<date>-<strategy>-seed<N>/``: ``cycles.csv``, ``events.json``,
``summary.json``). Exit 0 when the session ended without a halt and without an unsafe
command, 1 otherwise (the reason is printed), 2 on bad input.

With ``--study FILE --participant ID`` the session is one trial of a study (thesis §9.1):
at its end, time, wires cut, wrong wires, stations forfeited and safety interventions are
appended to the study file as the participant's next trial (``modelctl stats FILE``
summarises it). The file, the participant id and a duplicate trial are checked before
anything moves; a session halted by a fault (or Ctrl-C) records nothing and says so.
"""

from __future__ import annotations

import argparse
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
    p.add_argument("--study", type=Path, default=None, metavar="FILE",
                   help="append this session as a trial to the study file FILE (created "
                   "if missing; needs --participant)")
    p.add_argument("--participant", default=None, metavar="ID",
                   help="the participant of the trial (letters, digits, _ . -)")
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


def _study_order(args: argparse.Namespace) -> int | None:
    """The trial's order when the session is a study trial (checked before it starts)."""
    study = getattr(args, "study", None)
    participant = getattr(args, "participant", None)
    if study is None and participant is None:
        return None
    if study is None:
        raise_bad("--participant needs --study FILE (the study file to record the trial in)")
    if participant is None:
        raise_bad("--study needs --participant ID (who ran the trial)")
    from modelctl.experiment.study import next_order

    return next_order(study, participant, args.strategy)


def _record(args: argparse.Namespace, order: int, summary: dict[str, Any],
            finished_at: float | None) -> str:
    from modelctl.experiment.outcome import trial_from_summary
    from modelctl.experiment.study import append_trial

    seed = args.seed if args.master == "scripted" and args.arm == "sim" else None
    trial = trial_from_summary(summary, participant=args.participant, strategy=args.strategy,
                               order=order, finished_at=finished_at, seed=seed,
                               notes=f"master={args.master}")
    append_trial(args.study, trial)
    return (f"recorded trial {order} of participant {args.participant} ({args.strategy}) in "
            f"{args.study}: {trial.time_s:.1f} s, {trial.wires_cut} wires, "
            f"{trial.stations_forfeited} forfeited")


def run(args: argparse.Namespace) -> int:
    opts = _options(args)
    order = _study_order(args)
    with build_session(opts) as session:
        progress = None
        watchers: list[Any] = []
        finish = None
        if order is not None:
            from modelctl.experiment.outcome import FinishWatch

            finish = FinishWatch()
            watchers.append(finish)
        if not args.quiet and not args.json:
            progress = Progress()
            watchers.append(progress)
        if watchers:
            session.loop.p.watchers = tuple(watchers)
        try:
            summary = session.run()
        finally:
            if progress is not None:
                progress.end()
    if args.json:
        out = dict(summary)
        out["run_dir"] = str(session.run_dir) if session.run_dir else None
        print_json(out)
    else:
        print(format_summary(summary, session.run_dir))
    if summary["halt"] is not None:
        print(f"modelctl teleop: halted: {summary['halt']['message']}", file=sys.stderr)
        if order is not None:
            print(f"modelctl teleop: the trial is not recorded in {args.study} (a halted "
                  "session measures the fault, not the participant); run it again",
                  file=sys.stderr)
        return 1
    if order is not None:
        assert finish is not None
        print(_record(args, order, summary, finish.finished_at),
              file=sys.stderr if args.json else sys.stdout)
    if summary["unsafe_commands"]:
        return 1
    return 0
