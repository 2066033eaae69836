"""The per-participant table that the statistics work on, and the files it is read from.

Two file formats (``docs/experiment.md``):

- **wide** (the shipped thesis Table 9.1, ``data/thesis_table_9_1.csv``): one row per
  participant; a ``participant`` column and, for each strategy ``S``, the columns
  ``S_time_s`` and optionally ``S_score``, ``S_wires_cut``, ``S_wrong_wires``,
  ``S_stations_forfeited``, ``S_safety_interventions``. An empty cell is a missing value.
- **study** (:mod:`modelctl.experiment.study`): one row per trial; recognised by its
  header.

Both become a :class:`StudyTable`: for each measure and strategy one value per participant
(NaN where missing), aligned across strategies, so that paired comparisons pair the rows.
"""

from __future__ import annotations

import csv
import io
import math
from dataclasses import dataclass, field
from importlib import resources
from pathlib import Path

import numpy as np

from modelctl.experiment.study import COUNT_FIELDS, STUDY_COLUMNS, StudyError, Trial, parse_study

#: The measures a table may hold, in report order; ``time_s`` is required.
MEASURES: tuple[str, ...] = ("time_s", "score", *COUNT_FIELDS)
#: The shipped copy of thesis Table 9.1 (package data).
THESIS_TABLE = "thesis_table_9_1.csv"


@dataclass(frozen=True)
class StudyTable:
    """Values per measure and strategy, one per participant (``participants`` order)."""

    participants: tuple[str, ...]
    strategies: tuple[str, ...]
    values: dict[str, dict[str, np.ndarray]]      # measure -> strategy -> (n,) float, NaN = missing
    source: str
    format: str                                   # "wide" or "study"
    orders: dict[str, tuple[str, ...]] = field(default_factory=dict)   # study files only

    def measures(self) -> tuple[str, ...]:
        return tuple(m for m in MEASURES if m in self.values)

    def column(self, measure: str, strategy: str) -> np.ndarray:
        return self.values[measure][strategy]


def thesis_table() -> StudyTable:
    """Thesis Table 9.1 as shipped with the package."""
    text = resources.files("modelctl.experiment").joinpath("data", THESIS_TABLE).read_text(
        encoding="utf-8")
    return parse_table(text, f"thesis Table 9.1 ({THESIS_TABLE})")


def load_table(path: str | Path) -> StudyTable:
    """A wide table or a study file, recognised by its header."""
    path = Path(path)
    try:
        text = path.read_text(encoding="utf-8")
    except FileNotFoundError:
        raise StudyError(f"{path} does not exist: give a study file or a per-participant "
                         "table (or --thesis for the shipped Table 9.1)") from None
    except (OSError, UnicodeDecodeError) as exc:
        raise StudyError(f"cannot read {path}: {exc}") from None
    return parse_table(text, str(path))


def parse_table(text: str, source: str) -> StudyTable:
    first = next(csv.reader(io.StringIO(text)), None)
    if first is None:
        raise StudyError(f"{source} is empty: it needs a header line")
    header = tuple(c.strip() for c in first)
    if header == STUDY_COLUMNS:
        return from_trials(parse_study(text, Path(source)), source)
    return _parse_wide(text, source)


def from_trials(trials: list[Trial], source: str) -> StudyTable:
    """The per-participant table of a study file's trials (a missing trial is NaN)."""
    if not trials:
        raise StudyError(f"{source} holds no trials yet")
    participants = tuple(dict.fromkeys(t.participant for t in trials))
    strategies = tuple(dict.fromkeys(t.strategy for t in trials))
    row = {p: i for i, p in enumerate(participants)}
    values: dict[str, dict[str, np.ndarray]] = {
        m: {s: np.full(len(participants), np.nan) for s in strategies} for m in MEASURES}
    for t in trials:
        for m in MEASURES:
            v = getattr(t, m)
            values[m][t.strategy][row[t.participant]] = np.nan if v is None else float(v)
    if all(np.isnan(values["score"][s]).all() for s in strategies):
        del values["score"]
    orders = {p: tuple(t.strategy for t in sorted((t for t in trials if t.participant == p),
                                                   key=lambda t: t.order))
              for p in participants}
    return StudyTable(participants, strategies, values, source, "study", orders)


def _parse_wide(text: str, source: str) -> StudyTable:
    rows = [r for r in csv.reader(io.StringIO(text)) if r]
    header = [c.strip() for c in rows[0]]
    if not header or header[0] != "participant":
        raise StudyError(f"{source} line 1: the first column must be 'participant' (a wide "
                         "table: participant,S_time_s,S_score,... or a study file)")
    columns: dict[int, tuple[str, str]] = {}
    for j, name in enumerate(header[1:], start=1):
        measure = next((m for m in MEASURES if name.endswith("_" + m)), None)
        if measure is None or len(name) == len(measure) + 1:
            raise StudyError(f"{source} line 1: column {name!r} is not STRATEGY_MEASURE with "
                             f"a measure among {', '.join(MEASURES)}")
        columns[j] = (name[: -len(measure) - 1], measure)
    if len(set(columns.values())) != len(columns):
        raise StudyError(f"{source} line 1: a column appears twice")
    strategies = tuple(dict.fromkeys(s for s, _ in columns.values()))
    for s in strategies:
        if (s, "time_s") not in columns.values():
            raise StudyError(f"{source} line 1: strategy {s!r} has no {s}_time_s column")
    participants: list[str] = []
    data: dict[tuple[str, str], list[float]] = {key: [] for key in columns.values()}
    for lineno, row in enumerate(rows[1:], start=2):
        if len(row) != len(header):
            raise StudyError(f"{source} line {lineno}: {len(row)} fields instead of "
                             f"{len(header)}")
        pid = row[0].strip()
        if not pid or pid in participants:
            raise StudyError(f"{source} line {lineno}: participant {pid!r} is empty or "
                             "appears twice")
        participants.append(pid)
        for j, (s, m) in columns.items():
            data[(s, m)].append(_cell(row[j].strip(), m, source, lineno))
    if not participants:
        raise StudyError(f"{source} holds no participants")
    measures = [m for m in MEASURES if any(mm == m for _, mm in columns.values())]
    values = {m: {s: np.array(data[(s, m)]) if (s, m) in data
                  else np.full(len(participants), np.nan) for s in strategies}
              for m in measures}
    return StudyTable(tuple(participants), strategies, values, source, "wide")


def _cell(text: str, measure: str, source: str, lineno: int) -> float:
    if text == "":
        return math.nan
    try:
        value = float(text)
    except ValueError:
        raise StudyError(f"{source} line {lineno}: {measure} {text!r} is not a number") from None
    ok = math.isfinite(value) and (value > 0 if measure == "time_s" else value >= 0)
    if measure == "score":
        ok = ok and value == int(value) and 1 <= value <= 5
    elif measure != "time_s":
        ok = ok and value == int(value)
    if not ok:
        raise StudyError(f"{source} line {lineno}: {measure} {text!r} is out of range "
                         "(time_s > 0 s, score a whole number 1..5, counts whole numbers >= 0)")
    return value
