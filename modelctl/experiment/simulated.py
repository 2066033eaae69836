"""A simulated study, end to end: plan, run, write the study files, summarise.

``modelctl experiment`` is a thin shell around :func:`run_study`. Outputs:

- without ``--grid``: one study file (``docs/experiment.md``; the score column empty: a
  simulated operator gives no ease-of-use score, and none is invented);
- with ``--grid``: one study file per grid point, ``<stem>-g<k>.csv``, and an index
  ``<stem>-grid.csv`` with one row per point and strategy (:data:`GRID_COLUMNS`): the
  point's settings, the means of every measure and, against the first strategy, the
  mean paired time difference and its paired t-test p.

Rows are sorted by (participant, order). A trial halted twice (:data:`HALT_RETRIES`) is
left out and named on stderr; the statistics treat it as a missing trial. Every output
path is checked before the first trial runs, and each file is written atomically. The
finished trials are kept in a journal as they end (:mod:`modelctl.experiment.journal`),
so an interrupted study resumes.
"""

from __future__ import annotations

import csv
import io
import math
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from modelctl.errors import InputError
from modelctl.experiment import report
from modelctl.experiment.atomic import write_atomic
from modelctl.experiment.grid import GridPoint, format_value
from modelctl.experiment.paired import compare
from modelctl.experiment.simulate import TrialResult, TrialSpec, plan_study
from modelctl.experiment.study import Trial, render
from modelctl.experiment.table import StudyTable, from_trials

GRID_COLUMNS: tuple[str, ...] = (
    "point", "settings", "study_file", "strategy", "trials", "time_s_mean", "time_s_sd",
    "wires_cut_mean", "wrong_wires_mean", "stations_forfeited_mean",
    "safety_interventions_mean", "time_difference_vs_first_s", "time_t_test_p",
)


@dataclass(frozen=True)
class StudyOutput:
    point: GridPoint
    path: Path
    trials: tuple[Trial, ...]
    halted: tuple[TrialResult, ...]

    def table(self) -> StudyTable | None:
        return from_trials(list(self.trials), str(self.path)) if self.trials else None


def output_paths(out: Path, points: list[GridPoint]) -> tuple[list[Path], Path | None]:
    """The study file of each point and the grid index (None without a grid)."""
    if len(points) == 1 and points[0].index == 0:
        return [out], None
    suffix = out.suffix or ".csv"
    files = [out.with_name(f"{out.stem}-g{p.index}{suffix}") for p in points]
    return files, out.with_name(f"{out.stem}-grid{suffix}")


def check_outputs(paths: list[Path], existing_ok: bool = False) -> None:
    """Every output a .csv file in an existing folder, and none there yet (unless
    ``existing_ok``: a resumed study whose last run was stopped while writing them)."""
    for path in paths:
        if path.suffix.lower() != ".csv":
            raise InputError(f"--out {path}: a study file is a .csv file")
        if not path.parent.is_dir():
            raise InputError(f"the folder of {path} does not exist: create it first")
        if path.exists() and not existing_ok:
            raise InputError(f"{path} exists: a simulated study writes a new file; give "
                             "another --out or remove it")


def plan(participants: int, strategies: tuple[str, ...], seed: int, points: list[GridPoint],
         duration: float, out: Path, existing_ok: bool = False,
         **kwargs: object) -> tuple[list[TrialSpec], list[Path], Path | None]:
    """Check the arguments and outputs (:func:`check_outputs`); the specs of every trial."""
    if participants < 1:
        raise InputError("--participants must be at least 1")
    if not strategies:
        raise InputError("--strategies needs at least one strategy (e.g. ppc,bpsc)")
    if len(set(strategies)) != len(strategies):
        raise InputError(f"--strategies {','.join(strategies)}: a strategy is repeated")
    if not (math.isfinite(duration) and duration > 0):
        raise InputError("--duration must be a positive number of seconds")
    files, index = output_paths(out, points)
    check_outputs(files + ([index] if index else []), existing_ok)
    specs = plan_study(participants, strategies, seed, points, duration, **kwargs)  # type: ignore[arg-type]
    return specs, files, index


def collect(results: list[TrialResult], points: list[GridPoint],
            files: list[Path]) -> list[StudyOutput]:
    outputs = []
    for point, path in zip(points, files, strict=True):
        mine = [r for r in results if r.spec.point == point.index]
        trials = tuple(r.trial for r in mine if r.trial is not None)
        halted = tuple(r for r in mine if r.trial is None)
        outputs.append(StudyOutput(point, path, trials, halted))
    return outputs


def write_outputs(outputs: list[StudyOutput], index: Path | None,
                  strategies: tuple[str, ...]) -> None:
    for o in outputs:
        write_atomic(o.path, render(list(o.trials)).encode("utf-8"))
    if index is not None:
        write_atomic(index, grid_index(outputs, strategies).encode("utf-8"))


def grid_index(outputs: list[StudyOutput], strategies: tuple[str, ...]) -> str:
    """The text of ``<stem>-grid.csv`` (:data:`GRID_COLUMNS`)."""
    buf = io.StringIO()
    w = csv.writer(buf, lineterminator="\n")
    w.writerow(GRID_COLUMNS)
    for row in grid_rows(outputs, strategies):
        w.writerow(["" if v is None else format_value(v) if isinstance(v, float) else v
                    for v in row])
    return buf.getvalue()


def grid_rows(outputs: list[StudyOutput], strategies: tuple[str, ...]) -> list[list[object]]:
    rows: list[list[object]] = []
    for o in outputs:
        table = o.table()
        for s in strategies:
            trials = [t for t in o.trials if t.strategy == s]

            def mean(field: str, trials: list[Trial] = trials) -> float | None:
                return (float(np.mean([getattr(t, field) for t in trials]))
                        if trials else None)

            times = [t.time_s for t in trials]
            sd = float(np.std(times, ddof=1)) if len(times) > 1 else None
            diff = p = None
            if table is not None and s != strategies[0] and s in table.strategies \
                    and strategies[0] in table.strategies:
                res = compare("time_s", strategies[0], s, table.participants,
                              table.column("time_s", strategies[0]),
                              table.column("time_s", s), level=0.9, ordinal=False)
                if res is not None:
                    diff, p = res.mean_difference, res.t_test_p
            rows.append([o.point.index, o.point.label, o.path.name, s, len(trials),
                         mean("time_s"), sd, mean("wires_cut"), mean("wrong_wires"),
                         mean("stations_forfeited"), mean("safety_interventions"), diff, p])
    return rows


def render_grid(outputs: list[StudyOutput], strategies: tuple[str, ...]) -> str:
    """The grid index as an aligned text table (for the terminal)."""
    head = ("point", "settings", "strategy", "n", "time s", "sd", "wires", "wrong",
            "forfeited", "interv.", f"Δt vs {strategies[0]}", "p")

    def cell(v: object) -> str:
        if v is None:
            return "-"
        if isinstance(v, float):
            return f"{v:.3g}" if abs(v) < 1 else f"{v:.1f}"
        return str(v)

    body = [[cell(v) for i, v in enumerate(r) if i != 2] for r in grid_rows(outputs,
                                                                           strategies)]
    widths = [max(len(h), *(len(r[i]) for r in body)) for i, h in enumerate(head)]
    lines = ["  ".join(h.ljust(w) for h, w in zip(head, widths, strict=True))]
    lines += ["  ".join(c.ljust(w) for c, w in zip(r, widths, strict=True)) for r in body]
    return "\n".join(lines) + "\n"


def summary_text(outputs: list[StudyOutput], index: Path | None,
                 strategies: tuple[str, ...]) -> str:
    """The statistics of the study (``modelctl stats`` code), or the grid table."""
    if index is None:
        table = outputs[0].table()
        if table is None:
            return "no trial was recorded: nothing to summarise\n"
        return report.render(report.build(table))
    text = render_grid(outputs, strategies)
    return text + (f"\nper point: modelctl stats {outputs[0].path.name} … "
                   f"(one study file per point; index {index.name})\n")
