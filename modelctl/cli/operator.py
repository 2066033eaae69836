"""``modelctl operator``: the operator's station of a networked session (docs/network.md).

Reads the master (``--master scripted|sim|omni|replay:FILE``) and publishes its readings to
the arm's station (``modelctl teleop --master zenoh --listen ENDPOINT``) over Eclipse Zenoh,
at ``--rate`` (1 kHz by default); shows the state the arm's side publishes back (measured
joints, verdict, link figures, wires cut). The scripted operator sees the arm only through
that state. Ends when the arm's session ends (exit 0 unless it halted or saw an unsafe
command), after ``--duration``, or when a replay ends. The ``--fault-*`` options inject
faults between the stations (tests; both directions get the delay).

A station the arm's side does not hear says so in one line on stderr (where it connected,
what Zenoh reported, what to check) and exits 1: refused (TLS, the arm's access list) for
``--state-timeout`` s, nothing answering for ``--connect-timeout`` s, or, once the arm's
state came, none for ``--state-timeout`` s with the arm's side gone (``--connect-timeout``
s while it stays connected) (docs/network.md).
"""

from __future__ import annotations

import argparse
import sys
import time
from pathlib import Path
from typing import Any

from modelctl.cli._common import add_urdf_argument, finite_float, positive_int, print_json
from modelctl.errors import InputError
from modelctl.resources import ARM_URDF


def register(sub: argparse._SubParsersAction) -> None:
    from modelctl.net.link import (
        DEFAULT_ENDPOINT,
        DEFAULT_PREFIX,
        OPERATOR_CONNECT_TIMEOUT,
        OPERATOR_STATE_TIMEOUT,
    )

    p = sub.add_parser("operator", help="the operator's station of a networked session",
                       description=__doc__)
    p.add_argument("--connect", default=DEFAULT_ENDPOINT, metavar="ENDPOINT",
                   help=f"the arm's station (default {DEFAULT_ENDPOINT}); across machines "
                   "tls/HOST:PORT with --tls")
    p.add_argument("--master", default="scripted",
                   help="scripted (default: the simulated operator), sim, omni, replay:FILE")
    add_urdf_argument(p, ARM_URDF)
    p.add_argument("--scene", type=Path, default=None, metavar="PATH",
                   help="the scene the scripted operator works on (default: beside the URDF;"
                   " the same file as the arm's station)")
    p.add_argument("--seed", type=int, default=0, help="the scripted operator's seed")
    p.add_argument("--rate", type=finite_float, default=1000.0, metavar="HZ",
                   help="readings per second (default 1000)")
    p.add_argument("--duration", type=finite_float, default=None, metavar="S",
                   help="stop after S s (default: when the arm's session ends)")
    p.add_argument("--tls", type=Path, default=None, metavar="DIR",
                   help="certificate set (ca.pem, operator.pem, operator.key)")
    p.add_argument("--identity", default="operator",
                   help="this station's certificate in --tls (default operator)")
    p.add_argument("--key", default=DEFAULT_PREFIX, metavar="PREFIX",
                   help=f"key prefix of the messages (default {DEFAULT_PREFIX})")
    p.add_argument("--connect-timeout", type=finite_float, default=OPERATOR_CONNECT_TIMEOUT,
                   metavar="S", help="exit 1 if no arm's station answers and sends its state "
                   "within S s, or one stays connected without its state for S s (default "
                   f"{OPERATOR_CONNECT_TIMEOUT:g}: the arm's station may be started after this "
                   "one)")
    p.add_argument("--state-timeout", type=finite_float, default=OPERATOR_STATE_TIMEOUT,
                   metavar="S", help="exit 1 if refused (TLS, the arm's access list) for S s, "
                   "or if the arm's state stops and its side is gone for S s (default "
                   f"{OPERATOR_STATE_TIMEOUT:g})")
    f = p.add_argument_group("fault injection between the stations (tests)")
    f.add_argument("--fault-delay", type=finite_float, default=0.0, metavar="MS",
                   help="fixed delay of every message, both directions")
    f.add_argument("--fault-jitter", type=finite_float, default=0.0, metavar="MS",
                   help="± uniform jitter added to the delay")
    f.add_argument("--fault-loss", type=finite_float, default=0.0, metavar="P",
                   help="probability a reading is lost")
    f.add_argument("--fault-duplicate", type=finite_float, default=0.0, metavar="P",
                   help="probability a reading is sent twice")
    f.add_argument("--fault-reorder", type=finite_float, default=0.0, metavar="P",
                   help="probability a reading is held back 5 ms (overtaken)")
    f.add_argument("--fault-cut", default=None, metavar="AT,FOR",
                   help="cut the link AT s after the start for FOR s")
    f.add_argument("--fault-seed", type=positive_int, default=1, metavar="N")
    p.add_argument("--feedback", action="store_true",
                   help="render the force the arm's station sends (its session runs with "
                   "--feedback) on this station's master, within this station's own limits")
    p.add_argument("--force-timeout", type=finite_float, default=0.1, metavar="S",
                   help="with --feedback: a force older than S is dropped (default 0.1 s, "
                   "the arm's hold timeout: the link's delay, not the loop's)")
    p.add_argument("--quiet", action="store_true", help="no progress line")
    p.add_argument("--json", action="store_true", help="print the station's summary as JSON")
    p.set_defaults(run=run)


def fault_plan(args: argparse.Namespace) -> Any:
    from modelctl.net.faults import FaultPlan

    for name in ("loss", "duplicate", "reorder"):
        v = getattr(args, f"fault_{name}")
        if not 0.0 <= v <= 1.0:
            raise InputError(f"--fault-{name} {v:g} is not a probability in [0, 1]")
    if args.fault_delay < 0 or args.fault_jitter < 0 or args.fault_jitter > args.fault_delay:
        raise InputError("--fault-delay and --fault-jitter are milliseconds ≥ 0, the jitter "
                         "at most the delay")
    cut_at, cut_for = None, 0.0
    if args.fault_cut is not None:
        try:
            a, b = (float(x) for x in args.fault_cut.split(","))
        except ValueError:
            raise InputError(f"--fault-cut {args.fault_cut!r}: write AT,FOR in seconds, "
                             "e.g. 2,1.5") from None
        if a < 0 or b <= 0:
            raise InputError("--fault-cut AT,FOR: AT ≥ 0 and FOR > 0 seconds")
        cut_at, cut_for = a, b
    return FaultPlan(delay=args.fault_delay / 1e3, jitter=args.fault_jitter / 1e3,
                     loss=args.fault_loss, duplicate=args.fault_duplicate,
                     reorder=args.fault_reorder, cut_at=cut_at, cut_for=cut_for,
                     seed=args.fault_seed)


def open_operator_master(spec: str, clock: Any, urdf: Path | None, scene: Path | None,
                         seed: int, force: Any = None) -> tuple[Any, Any]:
    """The master of the station and, for the scripted operator, its task mirror;
    ``force`` (``ForceLimits``): its force output, for masters that have one."""
    from hardware.masters import open_master
    from hardware.masters.sim_omni import SimOmni

    if spec != "scripted":
        kind = spec.partition(":")[0]
        master = open_master(spec, clock=clock,
                             **({"force": force} if force is not None and kind == "omni"
                                else {}))
        if force is not None and isinstance(master, SimOmni):
            master.enable_force(force)
        return master, None
    from modelctl.config import load_config
    from modelctl.model import RobotModel
    from modelctl.operator.scripted import ScriptedOperator
    from modelctl.resources import shipped_urdf
    from modelctl.scene.scene import Scene, scene_path_for
    from modelctl.scene.task import TaskState

    path = urdf or shipped_urdf(ARM_URDF)
    model = RobotModel.from_urdf(path)
    config = load_config(model.urdf.path)
    table = config.safety.table if config.safety is not None else None
    scene_file = scene or scene_path_for(model.urdf.path)
    if not scene_file.exists():
        raise InputError(f"--scene {scene_file}: no such file; the scripted operator needs "
                         "the scene of the arm's station")
    task = TaskState(Scene.load(scene_file, table.height if table is not None else 0.0))
    from modelctl.operator.hand import CompliantHand
    from modelctl.operator.skill import OperatorSkill

    hand = SimOmni(clock)
    if force is not None:                      # motors, and a grasp the force displaces
        hand.enable_force(force)
        hand.hold(CompliantHand.from_skill(OperatorSkill()))
    return ScriptedOperator(hand, clock, task, seed=seed), task


def run(args: argparse.Namespace) -> int:
    from modelctl.clock import RealClock
    from modelctl.net.link import LinkOptions, TlsFiles, capture_zenoh_log, parse_endpoint
    from modelctl.net.publisher import OperatorStation

    if not 0 < args.rate <= 5000:
        raise InputError(f"--rate {args.rate:g} must be in (0, 5000] readings per second")
    if args.duration is not None and args.duration <= 0:
        raise InputError("--duration must be a positive number of seconds")
    for name in ("connect_timeout", "state_timeout"):
        if not 0 < getattr(args, name) < 1e6:
            raise InputError(f"--{name.replace('_', '-')} {getattr(args, name):g} must be a "
                             "positive number of seconds")
    plan = fault_plan(args)
    tls = TlsFiles.in_dir(args.tls, args.identity) if args.tls is not None else None
    link = LinkOptions(parse_endpoint(args.connect, "--connect"), listen=False, tls=tls,
                       prefix=args.key)
    clock = RealClock()
    force = None
    if args.feedback:
        from hardware.masters.force import ForceLimits

        if not args.force_timeout > 0:
            raise InputError("--force-timeout must be a positive number of seconds")
        force = ForceLimits(timeout=args.force_timeout)
    master, task = open_operator_master(args.master, clock, args.urdf, args.scene, args.seed,
                                        force)
    log = capture_zenoh_log()          # Zenoh logs on descriptor 1: keep stdout the result's
    progress = None if args.quiet or args.json else _Progress()
    try:
        station = OperatorStation(master, link, clock=clock, task=task, rate_hz=args.rate,
                                  faults=plan, on_state=progress,
                                  connect_timeout=args.connect_timeout,
                                  state_timeout=args.state_timeout, log=log,
                                  render_force=force is not None)
        try:
            why = station.run(args.duration)
        finally:
            station.close()
    finally:
        master.close()
        if progress is not None:
            progress.end()
        log.stop()                     # Zenoh's last lines before this command's own
    out = station.summary()
    out["stopped"] = why
    if args.json:
        print_json(out)
    else:
        end = out["arm_end"]
        print(f"operator: {out['readings_published']} readings published, "
              f"{out['states_received']} arm states received; stopped: {why}")
        if end is not None:
            halt = end.get("halt")
            print(f"arm: end {end.get('end')}, wires cut {end.get('wires_cut')}, unsafe "
                  f"commands {end.get('unsafe_commands')}"
                  + (f", halted: {halt['message']}" if halt else ""))
    end = out["arm_end"]
    if station.problem is not None:
        print(f"modelctl operator: {station.problem}", file=sys.stderr)
        return 1
    if end is not None and (end.get("halt") or end.get("unsafe_commands")):
        return 1
    return 0


class _Progress:
    """A line on stderr with what the arm's side reports."""

    def __init__(self, stream: Any = sys.stderr) -> None:
        self.stream = stream
        self.tty = bool(getattr(stream, "isatty", lambda: False)())
        self.every = 0.25 if self.tty else 5.0
        self._next = 0.0
        self.shown = False

    def __call__(self, st: Any) -> None:
        now = time.perf_counter()
        if now < self._next:
            return
        self._next = now + self.every
        from modelctl.net.messages import RED_CUT

        wires = sum(1 for b in st.progress if b & RED_CUT)
        delay = "-" if st.delay != st.delay else f"{st.delay * 1e3:5.1f} ms"
        line = (f"arm t {st.loop_t:7.2f} s  wires {wires}/{len(st.progress)}  link "
                f"{st.link_state:<7}  delay {delay}  {'engaged' if st.engaged else 'held':<7}"
                f"  unsafe {st.unsafe_commands}")
        self.stream.write(("\r" if self.tty else "") + line + ("" if self.tty else "\n"))
        self.stream.flush()
        self.shown = True

    def end(self) -> None:
        if self.shown and self.tty:
            self.stream.write("\n")
            self.stream.flush()
