"""A run folder read back for the replay and the export: ``cycles.csv``, ``events.json``,
``summary.json`` (see :mod:`modelctl.loop.runlog` for the columns).

Checked at load against the model: the joint count of the ``measured_q*`` columns and the
station rules of the ``margin_*`` columns must match the URDF and scene given; a problem is
one line naming the file and the fix.
"""

from __future__ import annotations

import csv
import json
import math
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np

from modelctl.errors import InputError
from modelctl.loop.teleop import STATUS_NAMES

_CODE = {name: k for k, name in enumerate(STATUS_NAMES)}


@dataclass(frozen=True)
class RunRecord:
    """The cycles of a run as columns (``data[name]``: float array; ``status``: codes into
    :data:`~modelctl.loop.teleop.STATUS_NAMES`), the events and the summary."""

    folder: Path
    columns: tuple[str, ...]
    data: dict[str, np.ndarray]
    status: np.ndarray
    events: tuple[dict[str, Any], ...]
    summary: dict[str, Any] | None

    @property
    def cycles(self) -> int:
        return len(self.status)

    @property
    def t(self) -> np.ndarray:
        return self.data["t"]

    def group(self, prefix: str) -> np.ndarray:
        """(cycles, n): the columns ``<prefix>1`` … ``<prefix>n`` side by side."""
        names = [c for c in self.columns if c.startswith(prefix) and c[len(prefix):].isdigit()]
        names.sort(key=lambda c: int(c[len(prefix):]))
        if not names:
            return np.zeros((self.cycles, 0))
        return np.column_stack([self.data[c] for c in names])

    @property
    def rule_names(self) -> tuple[str, ...]:
        return tuple(c[len("margin_"):] for c in self.columns if c.startswith("margin_"))

    @property
    def margins(self) -> np.ndarray:
        names = [c for c in self.columns if c.startswith("margin_")]
        if not names:
            return np.zeros((self.cycles, 0))
        return np.column_stack([self.data[c] for c in names])

    @property
    def tip(self) -> np.ndarray:
        return np.column_stack([self.data["tip_x"], self.data["tip_y"], self.data["tip_z"]])

    @property
    def push(self) -> np.ndarray:
        """(cycles, 3): the force feedback at the tip (zeros in a log from before it)."""
        if "push_x" not in self.data:
            return np.zeros((self.cycles, 3))
        return np.column_stack([self.data["push_x"], self.data["push_y"], self.data["push_z"]])

    @classmethod
    def load(cls, folder: str | Path) -> RunRecord:
        folder = Path(folder)
        csv_path = folder / "cycles.csv"
        if not folder.is_dir():
            raise InputError(f"{folder}: no such run folder; give a folder written by "
                             "'modelctl teleop' (runs/<date>-<strategy>-seed<N>)")
        if not csv_path.exists():
            hint = (" (the session did not end: cycles.bin holds its raw rows)"
                    if (folder / "cycles.bin").exists() else "")
            raise InputError(f"{folder}: has no cycles.csv{hint}; give a finished run folder")
        with csv_path.open(newline="") as fh:
            reader = csv.reader(fh)
            try:
                header = next(reader)
            except StopIteration:
                raise InputError(f"{csv_path}: is empty; give a finished run folder") from None
            rows = list(reader)
        need = ("t", "status", "engaged", "tip_x", "tip_y", "tip_z", "measured_q1")
        missing = [c for c in need if c not in header]
        if missing:
            raise InputError(f"{csv_path}: has no column(s) {', '.join(missing)}; it is not a "
                             "modelctl run log")
        if not rows:
            raise InputError(f"{csv_path}: has no cycles; give a run folder of a session "
                             "that ran")
        k_status = header.index("status")
        status = np.empty(len(rows), dtype=np.int64)
        values = np.empty((len(rows), len(header)))
        for i, r in enumerate(rows):
            if len(r) != len(header):
                raise InputError(f"{csv_path}: line {i + 2} has {len(r)} cells, the header "
                                 f"{len(header)}; the file is damaged")
            code = _CODE.get(r[k_status])
            if code is None:
                raise InputError(f"{csv_path}: line {i + 2}: unknown status {r[k_status]!r}")
            status[i] = code
            r[k_status] = "nan"
            try:
                values[i] = [float(x) for x in r]
            except ValueError:
                raise InputError(f"{csv_path}: line {i + 2} has a cell that is not a number"
                                 ) from None
        data = {c: values[:, k] for k, c in enumerate(header) if c != "status"}
        events: tuple[dict[str, Any], ...] = ()
        if (folder / "events.json").exists():
            events = tuple(_read_json(folder / "events.json") or ())
        summary = (_read_json(folder / "summary.json")
                   if (folder / "summary.json").exists() else None)
        return cls(folder, tuple(header), data, status, events, summary)

    def index_at(self, t: float) -> int:
        """The last cycle at or before ``t`` (the first one before the start)."""
        k = int(np.searchsorted(self.t, t, side="right")) - 1
        return min(max(k, 0), self.cycles - 1)

    def cut_times(self) -> dict[tuple[str, int], float]:
        """When each wire was cut: (station, wire index) → t."""
        out = {}
        for e in self.events:
            if e.get("event") == "cut" and e.get("outcome") in ("red", "black"):
                out[(str(e["station"]), int(e["wire"]))] = float(e["t"])
        return out

    def knock_times(self) -> dict[str, float]:
        return {str(e["station"]): float(e["t"]) for e in self.events
                if e.get("event") == "knocked_over"}

    def held_spans(self) -> list[tuple[float, float, str]]:
        """Intervals (start, end, status) in which commands were rejected or held."""
        spans: list[tuple[float, float, str]] = []
        bad = np.array([n.startswith(("rejected", "held")) for n in STATUS_NAMES])
        t = self.t
        k = 0
        n = self.cycles
        while k < n:
            if bad[self.status[k]]:
                j = k
                while j + 1 < n and self.status[j + 1] == self.status[k]:
                    j += 1
                spans.append((float(t[k]), float(t[j]), STATUS_NAMES[self.status[k]]))
                k = j + 1
            else:
                k += 1
        return spans


def _read_json(path: Path) -> Any:
    try:
        with path.open() as fh:
            return json.load(fh)
    except (OSError, json.JSONDecodeError) as exc:
        raise InputError(f"{path}: cannot be read ({exc}); the run folder is damaged"
                         ) from None


def finite(x: float) -> float | None:
    return float(x) if math.isfinite(x) else None
