"""What one teleoperation session measured, as the fields of a study-file trial (thesis §9.1).

The same code turns a session's summary into a :class:`~modelctl.experiment.study.Trial`
for ``modelctl teleop --study`` (a real or scripted participant) and for the simulated
studies of ``modelctl experiment``:

- ``time_s``: loop time from the session start to the first cycle in which every station
  was done (its red wire cut, knocked over or forfeited) or the operator gave up
  (:class:`FinishWatch`); a session stopped by its time cap (``end == "duration"``) or by
  the master ending records the time it ran, with a note;
- ``wires_cut`` / ``wrong_wires``: red / black wires cut;
- ``stations_forfeited``: stations whose red wire was not cut by the end (knocked over,
  skipped, or left undone when the operator gave up or the time ran out), so
  ``wires_cut + stations_forfeited`` is the number of stations;
- ``safety_interventions``: cycles in which the guard did not send the command as given
  (projected, rejected or held; cycles with the deadman released are not judged);
- ``notes``: how the session ended (``end=task_finished`` …).

A session halted by a fault (``summary["halt"]`` not null) measured the fault, not the
participant: :func:`trial_from_summary` refuses it (:class:`HaltedTrialError`) and the caller
records nothing, so the participant can run the strategy again (docs/experiment.md).
"""

from __future__ import annotations

from typing import Any

from modelctl.errors import ModelctlError
from modelctl.experiment.study import Trial

#: verdicts that are not an intervention of the guard
_NOT_INTERVENTIONS = ("accepted", "released")
#: ends of a session after which the participant had finished (or given up)
FINISHED_ENDS = ("task_finished", "operator_done")


class HaltedTrialError(ModelctlError):
    """The session was halted (a fault, or Ctrl-C): its trial is not recorded."""

    def __init__(self, cause: str, message: str) -> None:
        super().__init__(f"the session halted ({cause}: {message}); the trial is not "
                         "recorded")
        self.cause = cause


class FinishWatch:
    """A loop watcher: the loop time of the first cycle after which the task was finished
    or the operator was done (the loop itself settles for a while before it ends)."""

    __slots__ = ("finished_at",)

    def __init__(self) -> None:
        self.finished_at: float | None = None

    def __call__(self, loop: Any) -> None:
        if self.finished_at is not None:
            return
        task = loop.p.task
        if (task is not None and task.finished) or getattr(loop.p.master, "done", False):
            self.finished_at = float(loop.t)


def safety_interventions(status_counts: dict[str, int]) -> int:
    """Cycles in which the guard projected, rejected or held the command."""
    return int(sum(v for k, v in status_counts.items() if k not in _NOT_INTERVENTIONS))


def trial_from_summary(summary: dict[str, Any], *, participant: str, strategy: str,
                       order: int, finished_at: float | None, seed: int | None = None,
                       notes: str = "") -> Trial:
    """The study-file trial of a session that ended without a halt (else HaltedTrialError)."""
    halt = summary.get("halt")
    if halt is not None:
        raise HaltedTrialError(str(halt.get("cause")), str(halt.get("message")))
    end = summary.get("end") or "unknown"
    n_stations = len(summary.get("stations") or {})
    wires = int(summary["wires_cut"])
    time_s = float(summary["duration_s"])
    if end in FINISHED_ENDS and finished_at is not None and finished_at > 0:
        time_s = finished_at
    parts = [f"end={end}"]
    if end == "duration":
        parts.append("time cap reached")
    if notes:
        parts.append(notes)
    return Trial(participant=participant, strategy=strategy, order=order,
                 time_s=round(time_s, 6), wires_cut=wires,
                 wrong_wires=int(summary["wrong_wires_cut"]),
                 stations_forfeited=max(n_stations - wires, 0),
                 safety_interventions=safety_interventions(summary["status_counts"]),
                 seed=seed, notes="; ".join(parts))
