"""The progress of one wire-cutting session (thesis §9.1), mutable, one per session.

Per station, in task order: the red wire cut, black wires cut by mistake, and whether it
was lost (knocked over by the arm, or forfeited because the operator moved on to a later
station: "they forfeit the chance to engage that station and cannot go back").
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

from modelctl.scene.scene import Scene
from modelctl.scene.wire import Wire


@dataclass
class CutEvent:
    """One press of the cut button: the wire cut (None: nothing within reach) and where."""

    time: float
    tip: np.ndarray
    wire: Wire | None
    distance: float

    @property
    def outcome(self) -> str:
        if self.wire is None:
            return "missed"
        return "red" if self.wire.red else "black"


@dataclass
class StationProgress:
    red_cut: bool = False
    black_cut: list[int] = field(default_factory=list)
    #: None, "knocked" or "forfeited"
    lost: str | None = None

    @property
    def done(self) -> bool:
        return self.red_cut or self.lost is not None


class TaskState:
    """Where a session stands. ``current``: the index of the station to work on next."""

    def __init__(self, scene: Scene) -> None:
        self.scene = scene
        self.progress = [StationProgress() for _ in scene.stations]
        self.events: list[CutEvent] = []
        self.cut_wires: set[tuple[str, int]] = set()
        #: stations still standing (the guard's station rules and the contact check use it)
        self.standing = np.ones(len(scene.stations), dtype=bool)

    @property
    def current(self) -> int | None:
        for k, p in enumerate(self.progress):
            if not p.done:
                return k
        return None

    @property
    def finished(self) -> bool:
        return self.current is None

    @property
    def wires_cut(self) -> int:
        return sum(p.red_cut for p in self.progress)

    @property
    def wrong_wires_cut(self) -> int:
        return sum(len(p.black_cut) for p in self.progress)

    @property
    def stations_lost(self) -> int:
        return sum(p.lost is not None for p in self.progress)

    def cut(self, time: float, tip: np.ndarray) -> CutEvent:
        """The cut button was pressed with the cutter tip at ``tip`` (m, base frame)."""
        best, best_d = None, np.inf
        for k, station in enumerate(self.scene.stations):
            if not self.standing[k]:
                continue
            for w in station.wires:
                if (w.station, w.index) in self.cut_wires:
                    continue
                d = w.distance(tip)
                if d < best_d:
                    best, best_d = w, d
        if best is None or best_d > self.scene.cut_tolerance:
            event = CutEvent(time, tip.copy(), None, float(best_d))
        else:
            event = CutEvent(time, tip.copy(), best, float(best_d))
            self.cut_wires.add((best.station, best.index))
            k = next(i for i, s in enumerate(self.scene.stations) if s.name == best.station)
            for earlier in range(k):            # moving on forfeits the stations before
                if not self.progress[earlier].done:
                    self.progress[earlier].lost = "forfeited"
            if best.red:
                self.progress[k].red_cut = True
            else:
                self.progress[k].black_cut.append(best.index)
        self.events.append(event)
        return event

    def knock_over(self, k: int) -> None:
        """Station ``k`` was touched by the arm: it falls, and it is lost if not done."""
        if not self.scene.stations[k].knockable or not self.standing[k]:
            return
        self.standing[k] = False
        if not self.progress[k].done:
            self.progress[k].lost = "knocked"

    def summary(self) -> dict[str, object]:
        return {
            "wires_cut": self.wires_cut,
            "wrong_wires_cut": self.wrong_wires_cut,
            "stations_lost": self.stations_lost,
            "stations": {s.name: {"red_cut": p.red_cut, "black_cut": list(p.black_cut),
                                  "lost": p.lost}
                         for s, p in zip(self.scene.stations, self.progress, strict=True)},
        }
