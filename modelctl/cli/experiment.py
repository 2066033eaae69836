"""``modelctl experiment``: a simulated study of thesis §9 on the simulated arm.

N simulated participants (the scripted operator, each with its own reaction time, speed,
aim error and noise: ``OperatorSkill().varied``) each run every strategy once, in a
counterbalanced order (a cyclic Latin square: half start with each of two strategies),
on the simulated PowerCube arm in simulated time. The trials (time, wires cut, wrong
wires, stations forfeited, safety interventions; no score: none is invented) go to a
study file, summarised with the statistics of ``modelctl stats``. ``--grid`` sweeps
settings (docs/experiment.md). The same --seed gives the same study file whatever
--workers or --ray. A progress bar on stderr. Each finished trial is kept in
<out>.journal.jsonl as it ends: after Ctrl-C, a kill or a crash, the same command resumes
the study (only the unfinished trials run; the study file is the one an uninterrupted run
writes), --fresh starts it again; the journal is removed when the study is written. Exit 0;
1 if a trial halted (it is left out and named); 2 on bad input; 130 on Ctrl-C.
"""

from __future__ import annotations

import argparse
import os
import shlex
import sys
import time
from pathlib import Path

from modelctl.cli._common import add_urdf_argument, finite_float, positive_int
from modelctl.resources import ARM_URDF


def _strategies(text: str) -> tuple[str, ...]:
    names = tuple(s.strip() for s in text.split(",") if s.strip())
    if not names:
        raise argparse.ArgumentTypeError("give strategy names separated by commas, e.g. "
                                         "ppc,bpsc")
    return names


def register(sub: argparse._SubParsersAction) -> None:
    p = sub.add_parser("experiment", help="run a simulated study (thesis §9) on the "
                       "simulated arm", description=__doc__)
    p.add_argument("--participants", type=positive_int, default=10, metavar="N",
                   help="simulated participants (default 10, as the thesis)")
    p.add_argument("--strategies", type=_strategies, default=("ppc", "bpsc"), metavar="LIST",
                   help="strategies each participant runs, e.g. ppc,bpsc,hybrid "
                   "(default ppc,bpsc)")
    p.add_argument("--seed", type=int, default=0, help="the study seed (default 0)")
    p.add_argument("--workers", type=positive_int, default=None, metavar="N",
                   help="local worker processes (default 1: in this process); with --ray "
                   "local the CPUs of the local cluster (default: all)")
    p.add_argument("--ray", default=None, metavar="ADDRESS",
                   help="run the trials on a Ray cluster (ADDRESS, e.g. HEAD:6379 or auto; "
                   "'local' starts one here with --workers CPUs; extra: modelctl[ray])")
    p.add_argument("--grid", action="append", default=[], metavar="KEY=V1,V2",
                   help="sweep a setting (repeatable; the product of all is run): "
                   "STRATEGY.PARAM, alpha, qp, damper, feedback, rate, skill.FIELD, spread; "
                   "e.g. 'bpsc.max_speed=0.2,0.315' 'qp=on,off'")
    p.add_argument("--duration", type=finite_float, default=600.0, metavar="S",
                   help="time cap of one trial, s of simulated time (default 600)")
    p.add_argument("--out", type=Path, default=None, metavar="FILE",
                   help="the study file to write (default experiment-seed<S>.csv; with "
                   "--grid one file per point and <stem>-grid.csv)")
    add_urdf_argument(p, ARM_URDF)
    p.add_argument("--scene", type=Path, default=None, metavar="PATH",
                   help="scene file (default: <urdf stem>.scene.toml beside the URDF)")
    p.add_argument("--runs", type=Path, default=None, metavar="DIR",
                   help="also write each trial's run folder under DIR (default: none)")
    p.add_argument("--fresh", action="store_true",
                   help="discard the journal of an interrupted run of this study "
                   "(<out>.journal.jsonl) and run every trial again (default: resume it)")
    p.add_argument("--quiet", action="store_true", help="no progress bar")
    p.set_defaults(run=run)


def _number(value: float) -> str:
    short = f"{value:g}"
    return short if float(short) == value else repr(value)


def resume_command(args: argparse.Namespace, out: Path) -> str:
    """The command that resumes this study (every option that shapes it spelled out)."""
    parts = ["modelctl", "experiment", "--participants", str(args.participants),
             "--strategies", ",".join(args.strategies), "--seed", str(args.seed)]
    for grid in args.grid:
        parts += ["--grid", grid]
    parts += ["--duration", _number(args.duration), "--out", str(out)]
    if args.urdf is not None:
        parts += ["--urdf", str(args.urdf)]
    for folder in getattr(args, "package_dir", None) or []:
        parts += ["--package-dir", str(folder)]
    for flag in ("scene", "runs", "workers", "ray"):
        value = getattr(args, flag)
        if value is not None:
            parts += [f"--{flag}", str(value)]
    if args.quiet:
        parts.append("--quiet")
    return shlex.join(parts)


def run(args: argparse.Namespace) -> int:
    from modelctl.errors import InputError
    from modelctl.experiment.grid import parse_grid
    from modelctl.experiment.identity import study_identity
    from modelctl.experiment.journal import Journal, journal_path
    from modelctl.experiment.progress import ProgressBar, clock
    from modelctl.experiment.runner import TrialFailedError, run_trials
    from modelctl.experiment.simulate import TrialResult
    from modelctl.experiment.simulated import (
        check_outputs,
        collect,
        plan,
        summary_text,
        write_outputs,
    )

    strategies: tuple[str, ...] = args.strategies
    points = parse_grid(args.grid, strategies)
    out = args.out or Path(f"experiment-seed{args.seed}.csv")
    if args.runs is not None and not args.runs.is_dir():
        raise InputError(f"--runs {args.runs}: the folder does not exist; create it first")
    workers = args.workers or ((os.cpu_count() or 1) if args.ray == "local" else 1)
    where_kept = journal_path(out)
    resuming = where_kept.exists() and not args.fresh
    urdf = str(args.urdf) if args.urdf else None
    scene = str(args.scene) if args.scene else None
    runs = str(args.runs) if args.runs else None
    # a resumed study may find its outputs written (stopped after writing them): checked
    # below against the journal
    specs, files, index = plan(
        args.participants, strategies, args.seed, points, args.duration, out,
        existing_ok=resuming, urdf=urdf, scene=scene, run_dir=runs)
    identity = study_identity(specs, participants=args.participants, strategies=strategies,
                              seed=args.seed, points=points, duration=args.duration,
                              urdf=urdf, scene=scene, runs=runs)
    with Journal.open(where_kept, identity, specs, fresh=args.fresh) as journal:
        kept = dict(journal.results)
        if len(kept) < len(specs):        # outputs exist only if every trial had finished
            check_outputs(files + ([index] if index else []))
        where = (f"Ray ({args.ray})" if args.ray else f"{workers} worker process(es)"
                 if workers > 1 else "this process")
        print(f"modelctl experiment: {len(specs)} trials ({args.participants} participants "
              f"× {len(strategies)} strategies × {len(points)} grid point(s)), seed "
              f"{args.seed}, on {where}; finished trials are kept in {journal.path}",
              file=sys.stderr)
        if journal.discarded:
            print(f"modelctl experiment: --fresh: {journal.discarded} finished trial(s) of "
                  "the earlier run discarded", file=sys.stderr)
        if kept:
            torn = (" (the last record was cut short by the interruption: that trial runs "
                    "again)" if journal.torn else "")
            print(f"modelctl experiment: resuming: {len(kept)} of {len(specs)} trials "
                  f"already finished{torn}; --fresh runs them all again", file=sys.stderr)
        bar = ProgressBar(len(specs) - len(kept), enabled=not args.quiet)
        t0 = time.perf_counter()

        def done(r: TrialResult) -> None:
            what = ("halted" if r.trial is None else
                    f"{r.trial.wires_cut} wires, {r.trial.time_s:.0f} s")
            bar.advance(f"last: {r.spec.name}: {what}")

        try:
            try:
                results = run_trials(specs, workers=workers, ray=args.ray, on_result=done,
                                     journal=journal)
            finally:
                bar.close()
            wall = time.perf_counter() - t0
            outputs = collect(results, points, files)
            write_outputs(outputs, index, strategies)
            journal.remove()
        except KeyboardInterrupt:
            print(f"modelctl experiment: interrupted: {journal.kept()} of {len(specs)} "
                  f"trials kept in {journal.path}; resume with: {resume_command(args, out)}",
                  file=sys.stderr)
            return 130
        except TrialFailedError as exc:
            raise TrialFailedError(f"{exc} ({journal.kept()} of {len(specs)} trials "
                                   f"kept in {journal.path}: run the same command to "
                                   "resume)") from None
    new = [r for r in results if r.key not in kept]
    if new:
        sim_s = sum(r.trial.time_s for r in new if r.trial is not None)
        print(f"modelctl experiment: {len(new)} trials in {clock(wall)} "
              f"({len(new) / wall:.3f} trials/s, {sim_s / wall:.1f} s of simulated time per "
              "second)", file=sys.stderr)
    halted = [r for r in results if r.trial is None]
    for r in halted:
        assert r.halt is not None
        print(f"modelctl experiment: trial {r.spec.name} halted twice ({r.halt['cause']}: "
              f"{r.halt['message']}); not recorded", file=sys.stderr)
    print(summary_text(outputs, index, strategies), end="")
    for o in outputs:
        print(f"wrote {o.path}")
    if index is not None:
        print(f"wrote {index}")
    return 1 if halted else 0
