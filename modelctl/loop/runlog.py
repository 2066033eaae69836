"""The run folder: a per-cycle CSV log, an event log and ``summary.json``.

The loop fills one preallocated row per cycle (:meth:`RunLog.row`, :meth:`RunLog.commit`);
full blocks of rows are written as raw float64 by a background thread (``cycles.bin``), so
the loop neither waits for the disk nor competes for the interpreter with text
formatting; :meth:`RunLog.close` turns them into ``cycles.csv``. ``summary.json`` is written
last (temporary file, then rename): a run folder without it is a session that did not end
(the process died; ``cycles.bin`` then holds its rows, ``columns.json`` their names).

``cycles.csv`` columns (SI units, rad, m, s):

- ``t``: time on the loop's clock, s, from the session start;
- ``master_j1`` … ``master_jN``: the master's joint angles, ``buttons`` (bit mask:
  1 = cut, 2 = deadman), ``engaged`` (1 while the deadman holds the arm engaged);
- ``strategy_q1`` …: the strategy's command; ``smoothed_q1`` …: after the EWMA (eq. 7.2);
- ``status``: the guard's verdict (``accepted``, ``projected``, ``rejected_*``, ``held_*``,
  or ``released`` while the deadman is up and the arm holds);
- ``sent_q1`` …: the configuration sent to the arm; ``measured_q1`` …: the arm's measured
  position (reported with the cycle's acknowledgements, i.e. before the step);
- ``margin_<rule>``: every guard rule's margin (m or rad; negative = violated) of the
  command it judged; where it refused that command (``rejected_*``, ``held_*``) the arm was
  sent the configuration it had, whose margins are those of the last command sent (the
  summary's ``min_sent_margin``; ``modelctl plot``'s clearances);
- ``tip_x``, ``tip_y``, ``tip_z``: the measured cutter tip;
- ``force_x``, ``force_y``, ``force_z``: the force the master rendered on the operator's
  hand, N, in the Omni's device frame of the stylus tip (x right, y up, z toward the user),
  as its device layer reported it after the cycle (0 without force feedback);
- ``push_x``, ``push_y``, ``push_z``: that force as the arm feels it, N, in the world frame
  at the cutter tip: its magnitude, along the way the tip would move if the hand gave way
  to it (the stylus motion along the force, through the strategy's map, moved to the tip;
  the 3D view's arrow);
- ``compute_us``: the cycle's compute time (master read to the command handed to the bus);
- ``strategy_<name>``: a strategy's own columns, if it has any (``Strategy.log_fields``):
  the Cartesian strategy's ``strategy_dropped_yaw`` (the stylus yaw out of the arm's
  vertical plane that it could not follow, rad), ``strategy_sigma5`` (the 5-D task's
  singularity measure, m/rad) and ``strategy_slowdown`` (the singularity ramp's factor, 1:
  not slowed).
"""

from __future__ import annotations

import contextlib
import json
import os
import queue
import threading
from collections.abc import Sequence
from pathlib import Path
from typing import Any

import numpy as np

_BLOCK = 512


def write_json_atomic(path: Path, data: object) -> None:
    tmp = path.with_name(path.name + ".tmp")
    with tmp.open("w") as fh:
        json.dump(data, fh, indent=2, allow_nan=False, default=_jsonable)
        fh.write("\n")
        fh.flush()
        os.fsync(fh.fileno())
    os.replace(tmp, path)


def _jsonable(value: object) -> object:
    if isinstance(value, np.generic):
        return value.item()
    if isinstance(value, np.ndarray):
        return value.tolist()
    raise TypeError(f"cannot write {type(value).__name__} to JSON")


class RunLog:
    """Per-cycle rows of ``columns`` (floats) plus a text ``status`` column."""

    def __init__(self, folder: Path | None, columns: Sequence[str],
                 status_names: Sequence[str]) -> None:
        self.folder = folder
        self.columns = tuple(columns)
        self.status_index = self.columns.index("status")
        self.status_names = tuple(status_names)
        self._block = np.zeros((_BLOCK, len(self.columns)))
        self._k = 0
        self.rows = 0
        self.events: list[dict[str, Any]] = []
        self._queue: queue.Queue[np.ndarray | None] = queue.Queue()
        self._thread: threading.Thread | None = None
        self._error: BaseException | None = None

    def open(self) -> None:
        """Create the run folder and start the writer (the loop calls this when the session
        starts, so that bad input found while building leaves nothing behind)."""
        folder = self.folder
        if folder is not None and self._thread is None:
            folder.mkdir(parents=True, exist_ok=False)
            with (folder / "columns.json").open("w") as fh:
                json.dump({"columns": self.columns, "status": self.status_names}, fh)
            self._bin = (folder / "cycles.bin").open("wb")
            self._thread = threading.Thread(target=self._write, name="runlog", daemon=True)
            self._thread.start()

    def row(self) -> np.ndarray:
        """This cycle's row, to fill in place."""
        return self._block[self._k]

    def commit(self) -> None:
        self._k += 1
        self.rows += 1
        if self._k == _BLOCK:
            self._flush()

    def _flush(self) -> None:
        if self._k and self._thread is not None:
            self._queue.put(self._block[: self._k].copy())
        self._k = 0

    def event(self, t: float, kind: str, **data: Any) -> None:
        """A session event (engage, release, cut, knock-over, halt)."""
        self.events.append({"t": round(float(t), 6), "event": kind, **data})

    def _write(self) -> None:
        try:
            while True:
                block = self._queue.get()
                if block is None:
                    return
                self._bin.write(block.tobytes())
        except BaseException as exc:  # reported by close()
            self._error = exc

    def _to_csv(self) -> None:
        assert self.folder is not None
        raw = self.folder / "cycles.bin"
        data = np.fromfile(raw, dtype=np.float64).reshape(-1, len(self.columns))
        status, names = self.status_index, self.status_names
        tmp = self.folder / "cycles.csv.tmp"
        with tmp.open("w", newline="") as fh:
            fh.write(",".join(self.columns) + "\n")
            for r in data:
                cells = [f"{v:.9g}" for v in r]
                cells[status] = names[int(r[status])]
                fh.write(",".join(cells) + "\n")
        os.replace(tmp, self.folder / "cycles.csv")
        raw.unlink()
        (self.folder / "columns.json").unlink()

    def close(self, summary: dict[str, Any] | None) -> None:
        """Write what is left, the events and the summary."""
        self._flush()
        if self._thread is not None:
            self._queue.put(None)
            self._thread.join()
            self._bin.close()
            if self._error is not None:
                raise OSError(f"writing {self.folder}/cycles.bin failed: {self._error}")
            assert self.folder is not None
            self._to_csv()
            with (self.folder / "events.json").open("w") as fh:
                json.dump(self.events, fh, indent=1, default=_jsonable)
            if summary is not None:
                write_json_atomic(self.folder / "summary.json", summary)

    def abort(self) -> None:
        with contextlib.suppress(Exception):
            self.close(None)
