"""The trials of a simulated study: what each one runs (:class:`TrialSpec`), and running one.

:func:`plan_study` lays out every trial of every grid point (participants × strategies in
their counterbalanced order, seeds from :mod:`modelctl.experiment.design`) and checks the
settings of each point before anything runs. :func:`run_trial` runs one trial on the
simulated arm (``build_session`` with a simulated clock, the scripted operator with the
participant's skill and the trial's seed) and returns a picklable :class:`TrialResult`; it
is what every worker (a local process, a Ray task) executes. A trial only reads its spec,
so its result does not depend on where or when it runs.
"""

from __future__ import annotations

import time
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

from modelctl.experiment.design import (
    DEFAULT_SPREAD,
    participant_names,
    participant_skill,
    strategy_order,
    trial_seed,
)
from modelctl.experiment.grid import GridPoint, check_point
from modelctl.experiment.outcome import FinishWatch, HaltedTrialError, trial_from_summary
from modelctl.experiment.study import Trial
from modelctl.operator.skill import OperatorSkill

#: a halted simulated trial is run again this many times with the same seed (a halt that
#: does not repeat was the loaded machine's, e.g. a reply waiting for the interpreter)
HALT_RETRIES = 1
#: the loop's halt cause for Ctrl-C (``modelctl.loop.halt.Halt``): not a result of the
#: trial but the user stopping the study, so :func:`run_trial` raises KeyboardInterrupt
INTERRUPTED = "interrupted"


@dataclass(frozen=True)
class TrialSpec:
    """Everything one simulated trial needs (picklable; paths as text)."""

    point: int
    k: int                              # participant index, 0-based
    participant: str
    strategy: str
    order: int
    seed: int
    skill: OperatorSkill
    duration: float
    urdf: str | None = None
    scene: str | None = None
    no_scene: bool = False
    qp: bool | None = None
    #: the guard's velocity damper, force feedback on the master (None: as in the files)
    damper: bool | None = None
    feedback: bool | None = None
    rate_hz: float | None = None
    strategy_params: dict[str, Any] | None = None
    smoothing_alpha: tuple[float, ...] | None = None
    run_dir: str | None = None

    @property
    def name(self) -> str:
        point = f"g{self.point} " if self.point else ""
        return f"{point}{self.participant} {self.strategy} (trial {self.order})"

    @property
    def key(self) -> tuple[int, int, int]:
        """(grid point, participant, order): unique in a study, the order of its rows."""
        return (self.point, self.k, self.order)


@dataclass(frozen=True)
class TrialResult:
    """What a trial produced: its study-file row, or the halt that kept it out."""

    spec: TrialSpec
    trial: Trial | None
    halt: dict[str, str] | None = None
    wall_s: float = 0.0
    runs: int = 1
    end: str | None = None
    run_folder: str | None = None
    extra: dict[str, Any] = field(default_factory=dict)

    @property
    def key(self) -> tuple[int, int, int]:
        return self.spec.key


def plan_study(participants: int, strategies: tuple[str, ...], seed: int,
               points: list[GridPoint], duration: float, *, urdf: str | None = None,
               scene: str | None = None, no_scene: bool = False,
               run_dir: str | None = None) -> list[TrialSpec]:
    """Every trial of every grid point, sorted by (point, participant, order)."""
    names = participant_names(participants)
    specs: list[TrialSpec] = []
    for point in points:
        alpha = check_point(point, strategies, urdf)
        spread = float(point.get("spread", DEFAULT_SPREAD))
        changes = point.skill_changes()
        for k, name in enumerate(names):
            skill = participant_skill(seed, k, spread, changes=changes)
            for order, strategy in enumerate(strategy_order(k, strategies), start=1):
                rate = point.get("rate")
                specs.append(TrialSpec(
                    point=point.index, k=k, participant=name, strategy=strategy, order=order,
                    seed=trial_seed(seed, k, strategy), skill=skill, duration=duration,
                    urdf=urdf, scene=scene, no_scene=no_scene, qp=point.get("qp"),
                    damper=point.get("damper"), feedback=point.get("feedback"),
                    rate_hz=None if rate is None else float(rate),
                    strategy_params=point.strategy_params(strategy) or None,
                    smoothing_alpha=alpha, run_dir=run_dir))
    return specs


def run_trial(spec: TrialSpec) -> TrialResult:
    """Run one simulated trial (again, up to HALT_RETRIES times, if it halts). Ctrl-C during
    the trial (the loop halts with cause :data:`INTERRUPTED`) raises KeyboardInterrupt: the
    trial has no result, and the study stops rather than running it again."""
    result = _run_once(spec)
    runs = 1
    while result.halt is not None and runs <= HALT_RETRIES:
        runs += 1
        result = _run_once(spec)
    return TrialResult(result.spec, result.trial, result.halt, result.wall_s, runs,
                       result.end, result.run_folder, result.extra)


def _run_once(spec: TrialSpec) -> TrialResult:
    from modelctl.loop.session import SessionOptions, build_session

    run_dir = None
    if spec.run_dir is not None:
        run_dir = Path(spec.run_dir) / (f"g{spec.point}" if spec.point else "")
    opts = SessionOptions(
        urdf=Path(spec.urdf) if spec.urdf else None, strategy=spec.strategy,
        master="scripted", arm="sim", scene=Path(spec.scene) if spec.scene else None,
        no_scene=spec.no_scene, qp=spec.qp, damper=spec.damper, feedback=spec.feedback,
        rate_hz=spec.rate_hz, duration=spec.duration,
        seed=spec.seed, run_dir=run_dir,
        run_name=f"{spec.participant}-{spec.order}-{spec.strategy}-seed{spec.seed}",
        skill=spec.skill, strategy_params=spec.strategy_params,
        smoothing_alpha=spec.smoothing_alpha)
    t0 = time.perf_counter()
    with build_session(opts) as session:
        finish = FinishWatch()
        session.loop.p.watchers = (finish,)
        summary = session.run()
        folder = str(session.run_dir) if session.run_dir is not None else None
    wall = time.perf_counter() - t0
    try:
        trial = trial_from_summary(summary, participant=spec.participant,
                                   strategy=spec.strategy, order=spec.order,
                                   finished_at=finish.finished_at, seed=spec.seed,
                                   notes="simulated")
    except HaltedTrialError as exc:
        if exc.cause == INTERRUPTED:
            raise KeyboardInterrupt from None
        return TrialResult(spec, None, dict(summary["halt"]), wall, 1, summary.get("end"),
                           folder, {"summary": fingerprint(summary)})
    return TrialResult(spec, trial, None, wall, 1, summary.get("end"), folder,
                       {"summary": fingerprint(summary)})


#: summary keys that measure the machine (wall clock), not the simulated trial; so does
#: every key ending in ``_us`` (the loop's timing figures, microseconds of wall time)
_WALL_KEYS = ("wall_s", "start_s", "deadline_misses", "scheduling")


def fingerprint(summary: dict[str, Any]) -> dict[str, Any]:
    """The parts of a session summary that depend only on the trial (simulated time, the
    task, verdicts, distances): equal for equal specs wherever the trial ran."""
    return {k: v for k, v in summary.items()
            if k not in _WALL_KEYS and not k.endswith("_us")}
