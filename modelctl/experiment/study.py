"""The study file: one CSV row per trial of the §9 experiment, written atomically.

Columns, in this order (``STUDY_COLUMNS``; ``docs/experiment.md`` describes them)::

    participant,strategy,order,time_s,wires_cut,wrong_wires,stations_forfeited,
    safety_interventions,score,seed,notes

``score`` (ease of use, 1 = "too hard" … 5 = "very easy", thesis §9.1) stays empty until
the participant gives it (:func:`set_score`); ``seed`` and ``notes`` may be empty. A
participant runs each strategy once: the pair (participant, strategy) and the pair
(participant, order) are unique.

Every change rewrites the whole file through a temporary file in the same folder, which is
flushed, fsynced and renamed over the old one, so a crash at any moment leaves either the
previous file or the new one, never a half-written file. Changes are serialised by an
advisory lock on the folder.
"""

from __future__ import annotations

import contextlib
import csv
import fcntl
import io
import math
import numbers
import os
import re
from collections.abc import Iterator, Sequence
from dataclasses import dataclass, replace
from pathlib import Path

from modelctl.errors import InputError
from modelctl.experiment.atomic import write_atomic

#: The header of a study file, in order.
STUDY_COLUMNS: tuple[str, ...] = (
    "participant", "strategy", "order", "time_s", "wires_cut", "wrong_wires",
    "stations_forfeited", "safety_interventions", "score", "seed", "notes",
)
#: The ease-of-use scale of thesis §9.1.
SCORE_MIN, SCORE_MAX = 1, 5
#: The counted outcomes of a trial (whole numbers >= 0).
COUNT_FIELDS: tuple[str, ...] = ("wires_cut", "wrong_wires", "stations_forfeited",
                                 "safety_interventions")

_NAME = re.compile(r"^[A-Za-z0-9][A-Za-z0-9_.-]*$")


class StudyError(InputError):
    """A study file or a trial is malformed, inconsistent or refers to an unknown trial."""


@dataclass(frozen=True)
class Trial:
    """One participant's run of one strategy (thesis §9.1)."""

    participant: str
    strategy: str
    order: int                       # 1 = the participant's first run
    time_s: float                    # time to finish the task, s
    wires_cut: int                   # red wires cut
    wrong_wires: int                 # black wires cut
    stations_forfeited: int          # stations skipped or knocked over
    safety_interventions: int        # cycles the safety guard did not accept as commanded
    score: int | None = None         # ease of use 1..5; None until the participant scores
    seed: int | None = None          # simulator seed of a simulated run
    notes: str = ""

    def __post_init__(self) -> None:
        for name in ("participant", "strategy"):
            check_name(getattr(self, name), name)
        for name in ("order", *COUNT_FIELDS, "score", "seed"):     # numpy ints become int
            value = getattr(self, name)
            if _is_int(value):
                object.__setattr__(self, name, int(value))
        if isinstance(self.time_s, numbers.Real) and not isinstance(self.time_s, bool):
            object.__setattr__(self, "time_s", float(self.time_s))
        if not _is_int(self.order) or self.order < 1:
            raise StudyError(f"order {self.order!r} must be a whole number >= 1")
        if (not isinstance(self.time_s, float) or not math.isfinite(self.time_s)
                or self.time_s <= 0):
            raise StudyError(f"time_s {self.time_s!r} must be a finite number of seconds > 0")
        for name in COUNT_FIELDS:
            value = getattr(self, name)
            if not _is_int(value) or value < 0:
                raise StudyError(f"{name} {value!r} must be a whole number >= 0")
        if self.score is not None:
            check_score(self.score)
        if self.seed is not None and not _is_int(self.seed):
            raise StudyError(f"seed {self.seed!r} must be a whole number or empty")
        if not isinstance(self.notes, str) or "\n" in self.notes or "\r" in self.notes:
            raise StudyError("notes must be one line of text")

    def row(self) -> list[str]:
        """The trial as the fields of one CSV row, in ``STUDY_COLUMNS`` order."""
        return [self.participant, self.strategy, str(self.order), repr(float(self.time_s)),
                *(str(getattr(self, f)) for f in COUNT_FIELDS),
                "" if self.score is None else str(self.score),
                "" if self.seed is None else str(self.seed), self.notes]


def check_score(score: object) -> int:
    """The score as an int if it is a whole number on the 1..5 scale, else a StudyError."""
    if not _is_int(score) or not SCORE_MIN <= score <= SCORE_MAX:  # type: ignore[operator]
        raise StudyError(f"score {score!r} is not on the ease-of-use scale: give a whole "
                         f"number from {SCORE_MIN} (too hard) to {SCORE_MAX} (very easy)")
    return int(score)  # type: ignore[call-overload]


def parse_score(text: str) -> int:
    """A score typed by a person ("4"), validated; anything else is refused, never rounded."""
    try:
        value = int(text.strip())
    except ValueError:
        raise StudyError(f"score {text!r} is not a whole number: give one of "
                         f"{', '.join(map(str, range(SCORE_MIN, SCORE_MAX + 1)))}") from None
    return check_score(value)


def load_study(path: str | os.PathLike[str]) -> list[Trial]:
    """Every trial of the study file, in file order; a StudyError names a damaged line."""
    path = Path(path)
    try:
        text = path.read_text(encoding="utf-8")
    except FileNotFoundError:
        raise StudyError(f"study file {path} does not exist: record a trial first "
                         "(modelctl teleop --study FILE ...)") from None
    except (OSError, UnicodeDecodeError) as exc:
        raise StudyError(f"cannot read study file {path}: {exc}") from None
    return parse_study(text, path)


def check_name(value: object, what: str) -> str:
    """A participant or strategy id as the study file allows it, else a StudyError."""
    if not isinstance(value, str) or not _NAME.match(value):
        raise StudyError(f"{what} {value!r} must be letters, digits, '_', '.' or '-' "
                         "(starting with a letter or digit)")
    return value


def next_order(path: str | os.PathLike[str], participant: str, strategy: str) -> int:
    """The order of the participant's next trial (1 for a new participant), checked before a
    session starts: refused (StudyError) for a damaged file or a trial of this participant
    and strategy that is already recorded."""
    path = Path(path)
    check_name(participant, "participant")
    check_name(strategy, "strategy")
    if not path.parent.is_dir():
        raise StudyError(f"the folder of study file {path} does not exist: create it first")
    trials = load_study(path) if path.exists() else []
    mine = [t for t in trials if t.participant == participant]
    for t in mine:
        if t.strategy == strategy:
            raise StudyError(f"duplicate trial: participant {participant!r} already has a "
                             f"{strategy!r} trial in {path} (order {t.order}); choose another "
                             "strategy or participant")
    return max((t.order for t in mine), default=0) + 1


def append_trial(path: str | os.PathLike[str], trial: Trial) -> None:
    """Add one trial to the study file (created with its header if missing), atomically.

    Refused (StudyError, file untouched): a damaged file, a second trial of the same
    participant and strategy, or a second trial with the same participant and order.
    """
    path = Path(path)
    if not isinstance(trial, Trial):
        raise StudyError(f"append_trial needs a Trial, not {type(trial).__name__}")
    with _locked(path):
        trials = load_study(path) if path.exists() else []
        _check_new(trials, trial, path)
        _write_atomic(path, [*trials, trial])


def set_score(path: str | os.PathLike[str], participant: str, strategy: str, score: int,
              *, replace_score: bool = False) -> int | None:
    """Record the ease-of-use score a participant gave a strategy; returns the old score.

    Refused (StudyError, file untouched): unknown participant, a strategy the participant
    has not run, a score outside 1..5, or a trial that is already scored unless
    ``replace_score``.
    """
    path = Path(path)
    score = check_score(score)
    with _locked(path):
        trials = load_study(path)
        mine = [i for i, t in enumerate(trials) if t.participant == participant]
        if not mine:
            known = ", ".join(sorted({t.participant for t in trials})) or "none"
            raise StudyError(f"participant {participant!r} is not in {path} (known: {known})")
        hit = [i for i in mine if trials[i].strategy == strategy]
        if not hit:
            ran = ", ".join(trials[i].strategy for i in mine)
            raise StudyError(f"participant {participant!r} has no {strategy!r} trial in {path} "
                             f"(ran: {ran})")
        old = trials[hit[0]].score
        if old is not None and not replace_score:
            raise StudyError(f"participant {participant!r} already scored {strategy!r} {old}; "
                             "pass --replace to change it")
        trials[hit[0]] = replace(trials[hit[0]], score=score)
        _write_atomic(path, trials)
    return old


def render(trials: Sequence[Trial]) -> str:
    """The text of a study file holding these trials."""
    buf = io.StringIO()
    writer = csv.writer(buf, lineterminator="\n")
    writer.writerow(STUDY_COLUMNS)
    for trial in trials:
        writer.writerow(trial.row())
    return buf.getvalue()


def parse_study(text: str, path: Path) -> list[Trial]:
    rows = list(csv.reader(io.StringIO(text)))
    if not rows:
        raise StudyError(f"study file {path} is empty: it needs the header "
                         f"{','.join(STUDY_COLUMNS)}")
    if tuple(c.strip() for c in rows[0]) != STUDY_COLUMNS:
        raise StudyError(f"{path} line 1: not a study file header; expected "
                         f"{','.join(STUDY_COLUMNS)}")
    trials: list[Trial] = []
    for lineno, row in enumerate(rows[1:], start=2):
        if not row:
            continue
        if len(row) != len(STUDY_COLUMNS):
            raise StudyError(f"{path} line {lineno}: {len(row)} fields instead of "
                             f"{len(STUDY_COLUMNS)} (damaged or hand-edited line)")
        f = dict(zip(STUDY_COLUMNS, (c.strip() for c in row), strict=True))
        try:
            trial = Trial(
                participant=f["participant"], strategy=f["strategy"],
                order=_int(f["order"], "order"), time_s=_float(f["time_s"], "time_s"),
                **{name: _int(f[name], name) for name in COUNT_FIELDS},
                score=None if f["score"] == "" else _int(f["score"], "score"),
                seed=None if f["seed"] == "" else _int(f["seed"], "seed"),
                notes=f["notes"])
            _check_new(trials, trial, path)
        except StudyError as exc:
            raise StudyError(f"{path} line {lineno}: {exc}") from None
        trials.append(trial)
    return trials


def _check_new(trials: Sequence[Trial], trial: Trial, path: Path) -> None:
    for t in trials:
        if t.participant != trial.participant:
            continue
        if t.strategy == trial.strategy:
            raise StudyError(f"duplicate trial: participant {trial.participant!r} already has "
                             f"a {trial.strategy!r} trial in {path}")
        if t.order == trial.order:
            raise StudyError(f"participant {trial.participant!r} already has a trial with "
                             f"order {trial.order} ({t.strategy!r}) in {path}")


def _write_atomic(path: Path, trials: Sequence[Trial]) -> None:
    try:
        write_atomic(path, render(trials).encode("utf-8"))
    except OSError as exc:
        raise StudyError(f"cannot write {path}: {exc.strerror or exc}; the file is "
                         "unchanged") from None


@contextlib.contextmanager
def _locked(path: Path) -> Iterator[None]:
    """An exclusive advisory lock on the folder of ``path`` (the file itself is replaced)."""
    folder = path.parent if str(path.parent) else Path(".")
    try:
        fd = os.open(folder, os.O_RDONLY)
    except OSError as exc:
        raise StudyError(f"cannot open the folder of {path}: {exc.strerror}; create it "
                         "first") from None
    try:
        fcntl.flock(fd, fcntl.LOCK_EX)
        yield
    finally:
        os.close(fd)


def _int(text: str, name: str) -> int:
    try:
        return int(text)
    except ValueError:
        raise StudyError(f"{name} {text!r} is not a whole number") from None


def _float(text: str, name: str) -> float:
    try:
        return float(text)
    except ValueError:
        raise StudyError(f"{name} {text!r} is not a number") from None


def _is_int(value: object) -> bool:
    return isinstance(value, numbers.Integral) and not isinstance(value, bool)
