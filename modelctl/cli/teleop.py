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
import contextlib
import math
import sys
import threading
from pathlib import Path
from typing import TYPE_CHECKING, Any

from modelctl.cli._common import add_urdf_argument, finite_float, print_json
from modelctl.resources import ARM_URDF

if TYPE_CHECKING:
    from modelctl.loop.session import Session, SessionOptions
    from modelctl.loop.teleop import TeleopLoop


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
    p.add_argument("--damper", action=argparse.BooleanOptionalAction, default=None,
                   help="the guard's velocity damper: slow down near obstacles instead of "
                   "stopping at them (default: [damper] enabled of the configuration, off)")
    p.add_argument("--solver", default=None, help="QP solver (default: [guard] solver)")
    p.add_argument("--rate", type=finite_float, default=None, metavar="HZ",
                   help="loop rate (default: [loop] rate_hz, 100 Hz)")
    p.add_argument("--duration", type=finite_float, default=None, metavar="S",
                   help="stop after S s of loop time (default: when the task is done; "
                   "600 s for the scripted operator)")
    p.add_argument("--seed", type=int, default=0, help="the scripted operator's seed")
    p.add_argument("--realtime", action="store_true",
                   help="run a simulated session on the real clock: the simulated arm and the "
                   "bus monitor in their own processes, the master sampled at 1 kHz")
    p.add_argument("--feedback", action=argparse.BooleanOptionalAction, default=None,
                   help="force feedback on the master: the operator feels the guard's "
                   "boundaries (default: [feedback] enabled of the .teleop.toml, off)")
    p.add_argument("--scheduling", choices=("fifo", "nice", "normal"), default=None,
                   help="on the real clock, the priority of the loop, the simulated arm and "
                   "the monitor: SCHED_FIFO, else lower nice values (fifo), lower nice "
                   "values only (nice), or none (normal); default: [loop] scheduling, fifo")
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
    add_network_arguments(p)
    p.add_argument("--view", action="store_true",
                   help="show the session live in the browser (read-only 3D view)")
    p.add_argument("--host", default=None, metavar="ADDR",
                   help="address the view listens on (default 127.0.0.1; any other lets "
                   "anyone on that network watch)")
    p.add_argument("--port", type=int, default=None, metavar="N",
                   help="port of the view (default 8080)")
    p.set_defaults(run=run)


def add_network_arguments(p: argparse.ArgumentParser) -> None:
    """``--master zenoh``: the arm's station of a networked session (docs/network.md)."""
    from modelctl.net.link import DEFAULT_ENDPOINT, DEFAULT_PREFIX

    g = p.add_argument_group("network master (--master zenoh; see docs/network.md)")
    g.add_argument("--listen", default=DEFAULT_ENDPOINT, metavar="ENDPOINT",
                   help=f"where the operator's station connects (default {DEFAULT_ENDPOINT}, "
                   "this machine only); across machines tls/HOST:PORT with --tls")
    g.add_argument("--tls", type=Path, default=None, metavar="DIR",
                   help="certificate set (ca.pem, arm.pem, arm.key; 'modelctl certs DIR')")
    g.add_argument("--identity", default="arm", help="this station's certificate in --tls "
                   "(default arm)")
    g.add_argument("--operator-cn", default="operator", metavar="NAME",
                   help="the certificate common name allowed to publish readings "
                   "(default operator)")
    g.add_argument("--key", default=DEFAULT_PREFIX, metavar="PREFIX",
                   help=f"key prefix of the messages (default {DEFAULT_PREFIX})")
    g.add_argument("--hold-timeout", type=finite_float, default=0.1, metavar="S",
                   help="hold the arm on a reading older than S (default 0.1 s)")
    g.add_argument("--halt-timeout", type=finite_float, default=1.0, metavar="S",
                   help="halt when no valid reading came for S (default 1.0 s)")
    g.add_argument("--connect-timeout", type=finite_float, default=60.0, metavar="S",
                   help="halt when the operator has not connected after S (default 60 s)")
    g.add_argument("--rearm", default="edge", choices=("edge", "release"),
                   help="after a hold: re-engage on the deadman of the next fresh reading "
                   "(edge, default) or only after a release and a new press (release)")


def _network(args: argparse.Namespace) -> tuple[object, object]:
    if args.master != "zenoh":
        return None, None
    from modelctl.net.link import LinkOptions, TlsFiles, native_output_to_stderr, parse_endpoint
    from modelctl.net.settings import NetSettings


    tls = TlsFiles.in_dir(args.tls, args.identity) if args.tls is not None else None
    link = LinkOptions(parse_endpoint(args.listen, "--listen"), listen=True, tls=tls,
                       operator_cn=args.operator_cn, prefix=args.key)
    net = NetSettings(hold_timeout=args.hold_timeout, halt_timeout=args.halt_timeout,
                      connect_timeout=args.connect_timeout, rearm=args.rearm)
    native_output_to_stderr()          # Zenoh logs on descriptor 1: keep stdout the result's
    return link, net


def build_session(opts: SessionOptions) -> Session:
    """The session of ``opts`` (the loop's parts are imported only when one is built)."""
    from modelctl.loop.session import build_session as build

    return build(opts)


def _options(args: argparse.Namespace) -> SessionOptions:
    from modelctl.loop.session import SessionOptions

    duration = args.duration
    if duration is None and args.master == "scripted":
        duration = 600.0
    if duration is not None and duration <= 0:
        raise_bad("--duration must be a positive number of seconds")
    listen, net = _network(args)
    return SessionOptions(urdf=args.urdf, strategy=args.strategy, master=args.master,
                          listen=listen, net=net, arm=args.arm, scene=args.scene,
                          no_scene=args.no_scene, qp=args.qp, damper=args.damper,
                          solver=args.solver, rate_hz=args.rate, duration=duration,
                          seed=args.seed, realtime=args.realtime, scheduling=args.scheduling,
                          feedback=args.feedback,
                          run_dir=None if args.no_log else args.runs)


def raise_bad(message: str) -> None:
    from modelctl.errors import InputError

    raise InputError(message)


class Progress:
    """A live line on stderr: time, wires cut, cycles, held/rejected commands.

    A watcher of the loop that costs the loop nothing: the first call starts a thread that
    formats and writes the line every ``every`` s from the loop's counters, so a slow or
    blocked terminal can never delay a cycle."""

    def __init__(self, stream: Any = sys.stderr, every: float = 0.25,
                 scheduling: str | None = None) -> None:
        self.stream = stream
        #: on the real clock the thread runs at the loop's priority: it takes the
        #: interpreter lock the loop needs, and must not be preempted while it holds it
        self.scheduling = scheduling
        self.tty = bool(getattr(stream, "isatty", lambda: False)())
        # a terminal gets a line rewritten in place; a log file a line every few seconds
        self.every = every if self.tty else 5.0
        self.shown = False
        self._thread: threading.Thread | None = None
        self._stop = threading.Event()

    def __call__(self, loop: TeleopLoop) -> None:
        if self._thread is None:
            self._thread = threading.Thread(target=self._run, args=(loop,), daemon=True,
                                            name="progress-line")
            self._thread.start()

    def _run(self, loop: TeleopLoop) -> None:
        if self.scheduling is not None:
            from hardware.priority import raise_priority

            raise_priority("loop", self.scheduling)
        while not self._stop.wait(self.every):
            self._write(loop)

    def _write(self, loop: TeleopLoop) -> None:
        try:
            self.stream.write(("\r" if self.tty else "") + self.line(loop)
                              + ("" if self.tty else "\n"))
            self.stream.flush()
        except (OSError, ValueError, RuntimeError):
            return  # a closed stream, or counters read mid-update: the next line will do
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
        self._stop.set()
        if self._thread is not None:
            self._thread.join(timeout=1.0)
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
        *_network_rows(s),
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


def _network_rows(s: dict[str, Any]) -> list[tuple[str, str]]:
    n = s.get("net")
    if not n:
        return []
    d = n["delay"]
    delay = ("-" if d["median_ms"] is None else
             f"median {d['median_ms']:.1f} ms, p99 {d['p99_ms']:.1f} ms, jitter "
             f"{d['jitter_ms']:.1f} ms")
    return [("network", f"{n['endpoint']} ({'tls' if n['tls'] else 'loopback tcp'}): "
                        f"{n['accepted']} readings taken, {n['dropped']} dropped, "
                        f"{n['refused']} refused, {n['holds']} holds ({n['hold_s']:.2f} s)"),
            ("one-way delay", delay)]


def _say_processes(session: Any) -> None:
    """Where the parts of a real-time session run (one line; tools can watch the bus)."""
    parts = []
    ap = session.arm_process
    if ap is not None:
        parts.append(f"simulated arm in process {ap.pid} on loopcan channel {ap.channel!r}")
    mon = session.loop.p.monitor
    pid = getattr(mon, "pid", None)
    if pid is not None:
        parts.append(f"bus monitor in process {pid}")
    if parts:
        print("modelctl teleop: " + "; ".join(parts), file=sys.stderr, flush=True)


def run(args: argparse.Namespace) -> int:
    opts = _options(args)
    if not args.view and (args.host is not None or args.port is not None):
        raise_bad("--host and --port belong to --view; add --view")
    order = _study_order(args)
    with build_session(opts) as session, contextlib.ExitStack() as stack:
        watchers: list[Any] = []
        view = None
        if not args.quiet:
            _say_processes(session)
        if args.view:
            from modelctl.view.live import LiveView
            from modelctl.view.server import DEFAULT_HOST, DEFAULT_PORT

            view = stack.enter_context(LiveView.start(
                session, args.host or DEFAULT_HOST,
                DEFAULT_PORT if args.port is None else args.port))
            print(f"modelctl teleop: live view at {view.url}", file=sys.stderr, flush=True)
            watchers.append(view.feed)
        progress = None
        finish = None
        if order is not None:
            from modelctl.experiment.outcome import FinishWatch

            finish = FinishWatch()
            watchers.append(finish)
        if not args.quiet and not args.json:
            realtime = bool(getattr(session.clock, "realtime", False))
            progress = Progress(scheduling=session.loop.p.settings.scheduling
                                if realtime else None)
            watchers.append(progress)
        if watchers:
            loop = session.loop
            loop.p.watchers = (*loop.p.watchers, *watchers)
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
