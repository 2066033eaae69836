"""Replay of a recorded master trajectory from a CSV file (``--master replay:FILE``).

File format (one header line, then one line per sample; comma-separated, UTF-8)::

    time,j1,j2,j3,j4,j5,j6,buttons
    0.000,0.0,0.2618,-0.3665,0.0,0.7854,0.0,0
    0.010,0.001,0.2618,-0.3665,0.0,0.7854,0.0,2

- ``time``: s, strictly increasing; it may start anywhere (only differences count).
- ``j1`` … ``j6``: the master's joint angles, rad, in the raw convention of
  :class:`modelctl.seams.MasterState` for the Omni: θ1 waist, θ2 shoulder, θ3 the ABSOLUTE
  lower-arm angle, θ4 … θ6 gimbal yaw, pitch, roll. The file is replayed as it is: nothing is
  converted, so record it in this convention.
- ``buttons``: integer bit mask, bit 0 (1) = CUT (blue/grey, button 1), bit 1 (2) = DEADMAN
  (white, button 2).
- The columns may come in any order; further columns are ignored (a recorder may add its
  own). Blank lines are skipped. Every number must be finite.

Replay runs on the loop's clock: time 0 of the file (its first sample) is the moment of
the first ``read()``. Between samples the joints are interpolated linearly and the buttons
hold the value of the earlier sample. After the last sample the reading stays at the last
sample WITH ITS OWN (old) TIMESTAMP, so the loop's stale-input check sees that the recording
has ended and halts the arm; with ``loop=True`` the file starts again instead (the reading
jumps from the last sample back to the first, and is always stamped now).

A malformed file (unreadable, no header, missing columns, a non-number, NaN or inf, time
not strictly increasing, a non-integer or negative button mask, no samples) raises
:class:`~hardware.masters.errors.MasterInputError` (a :class:`modelctl.seams.DeviceError`
and a ``ValueError``) with one line naming the file, the line and the fix.
:func:`write_replay_csv` writes the format (tests, the trajectory recorder).

Depends only on ``modelctl.seams``.
"""

from __future__ import annotations

import bisect
import csv
import math
import os
import tempfile
from collections.abc import Iterable
from pathlib import Path

import numpy as np

from modelctl.seams import Clock, MasterState

from .errors import MasterInputError

JOINT_COLUMNS = ("j1", "j2", "j3", "j4", "j5", "j6")
COLUMNS = ("time", *JOINT_COLUMNS, "buttons")


def _number(path: Path, lineno: int, column: str, text: str) -> float:
    try:
        value = float(text)
    except ValueError:
        raise MasterInputError(
            f"{path}:{lineno}: column {column!r} is {text!r}, not a number; write a decimal "
            "number (s for time, rad for j1 … j6)") from None
    if not math.isfinite(value):
        raise MasterInputError(
            f"{path}:{lineno}: column {column!r} is {text!r}; every value must be finite "
            "(no NaN or inf): fix or drop the sample")
    return value


def _mask(path: Path, lineno: int, text: str) -> int:
    try:
        value = int(text.strip())
    except ValueError:
        raise MasterInputError(
            f"{path}:{lineno}: column 'buttons' is {text!r}; write an integer bit mask "
            "(1 = CUT, 2 = DEADMAN, 3 = both, 0 = none)") from None
    if value < 0:
        raise MasterInputError(
            f"{path}:{lineno}: column 'buttons' is {value}; the bit mask must be >= 0 "
            "(1 = CUT, 2 = DEADMAN)")
    return value


def read_replay_csv(path: str | os.PathLike[str]) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Read and check a replay file: ``(times (n,), joints (n, 6), buttons (n,))``."""
    p = Path(path)
    try:
        text = p.read_text(encoding="utf-8")
    except (OSError, UnicodeDecodeError) as exc:
        reason = exc.strerror if isinstance(exc, OSError) and exc.strerror else str(exc)
        raise MasterInputError(
            f"{p}: cannot read the replay file ({reason}); give an existing CSV file "
            f"with the columns {','.join(COLUMNS)}") from None
    rows = [(n, line) for n, line in enumerate(text.splitlines(), start=1) if line.strip()]
    if not rows:
        raise MasterInputError(
            f"{p}: the replay file is empty; it needs the header {','.join(COLUMNS)} "
            "and at least one sample")
    head_no, head_line = rows[0]
    header = [h.strip() for h in next(csv.reader([head_line]))]
    missing = [c for c in COLUMNS if c not in header]
    if missing:
        raise MasterInputError(
            f"{p}:{head_no}: the header lacks the column(s) {','.join(missing)}; the first "
            f"line must name the columns {','.join(COLUMNS)}")
    dupes = sorted({c for c in COLUMNS if header.count(c) > 1})
    if dupes:
        raise MasterInputError(
            f"{p}:{head_no}: the header names {','.join(dupes)} more than once; name each "
            "column once")
    index = {c: header.index(c) for c in COLUMNS}
    if len(rows) == 1:
        raise MasterInputError(
            f"{p}: the replay file has a header but no samples; add at least one line "
            "of values")
    n = len(rows) - 1
    times = np.empty(n)
    joints = np.empty((n, 6))
    buttons = np.empty(n, dtype=np.int64)
    for k, (lineno, line) in enumerate(rows[1:]):
        cells = next(csv.reader([line]))
        if len(cells) != len(header):
            raise MasterInputError(
                f"{p}:{lineno}: {len(cells)} values for {len(header)} columns; give one value "
                "per header column")
        times[k] = _number(p, lineno, "time", cells[index["time"]])
        for i, c in enumerate(JOINT_COLUMNS):
            joints[k, i] = _number(p, lineno, c, cells[index[c]])
        buttons[k] = _mask(p, lineno, cells[index["buttons"]])
        if k > 0 and times[k] <= times[k - 1]:
            raise MasterInputError(
                f"{p}:{lineno}: time {float(times[k])!r} s does not increase (the previous "
                f"sample is at {float(times[k - 1])!r} s); times must be strictly increasing")
    return times, joints, buttons


class ReplayMaster:
    """A :class:`modelctl.seams.Master` replaying :func:`read_replay_csv` data on ``clock``.

    The file is read and checked once, here; ``read()`` allocates nothing and never blocks
    (a binary search on the sample times).
    """

    n_joints = 6

    def __init__(self, path: str | os.PathLike[str], *, clock: Clock, loop: bool = False
                 ) -> None:
        self.path = Path(path)
        self._clock = clock
        self.loop = bool(loop)
        times, joints, buttons = read_replay_csv(self.path)
        self._t0_file = float(times[0])
        self._offsets = [float(t) - self._t0_file for t in times]   # from 0
        self.duration = self._offsets[-1]
        self._joints = joints
        self._buttons = [int(b) for b in buttons]
        self._start: float | None = None
        self._tmp = np.empty(6)
        self._state = MasterState(0.0, np.empty(6), 0)

    @property
    def started(self) -> float | None:
        """Clock time of the first ``read()`` (time 0 of the file), or None before it."""
        return self._start

    @property
    def ended(self) -> bool:
        """True once the clock is past the last sample (never with ``loop=True``)."""
        return (self._start is not None and not self.loop
                and self._clock.now() - self._start > self.duration)

    def read(self) -> MasterState:
        """The recording at the clock's now (see the module docstring for the end). The
        same :class:`MasterState` is returned and overwritten by every call."""
        now = self._clock.now()
        if self._start is None:
            self._start = now
        s = self._state
        elapsed = max(now - self._start, 0.0)       # a clock never runs back; be sure
        if elapsed >= self.duration:
            if self.loop and self.duration > 0:
                elapsed = math.fmod(elapsed, self.duration)
            else:
                s.joints[:] = self._joints[-1]
                s.buttons = self._buttons[-1]
                # the end: the last sample keeps its own time, so the reading goes stale
                # (a looped single sample is a constant, always fresh)
                s.time = now if self.loop else self._start + self.duration
                return s
        k = bisect.bisect_right(self._offsets, elapsed) - 1        # offsets[k] <= elapsed
        a, b = self._joints[k], self._joints[k + 1]
        w = (elapsed - self._offsets[k]) / (self._offsets[k + 1] - self._offsets[k])
        np.subtract(b, a, out=self._tmp)
        self._tmp *= w
        np.add(a, self._tmp, out=s.joints)
        s.buttons = self._buttons[k]
        s.time = now
        return s

    def close(self) -> None:
        """Nothing to release (the file was read at construction)."""


def write_replay_csv(path: str | os.PathLike[str], rows: Iterable[object]) -> int:
    """Write a replay file: ``rows`` of :class:`MasterState` or ``(time, joints, buttons)``
    with six joints (rad, raw convention) each. Numbers are written with ``repr`` (they read
    back bit for bit). The file appears only when complete (written beside it, then renamed);
    on an error nothing is left. Returns the number of samples written."""
    p = Path(path)
    fd, tmp = tempfile.mkstemp(prefix=f".{p.name}.", suffix=".tmp", dir=p.parent or ".")
    count = 0
    try:
        with os.fdopen(fd, "w", encoding="utf-8", newline="") as f:
            f.write(",".join(COLUMNS) + "\n")
            last = -math.inf
            for row in rows:
                if isinstance(row, MasterState):
                    t, q, b = row.time, row.joints, row.buttons
                else:
                    t, q, b = row  # type: ignore[misc]
                t = float(t)
                q = np.asarray(q, dtype=float)
                if q.shape != (6,) or not np.all(np.isfinite(q)) or not math.isfinite(t):
                    raise MasterInputError(
                        f"{p}: sample {count + 1} needs a finite time and 6 finite joint "
                        f"angles, got time {t!r}, joints {q.tolist()}")
                if t <= last:
                    raise MasterInputError(
                        f"{p}: sample {count + 1} at {t!r} s does not come after {last!r} s; "
                        "times must be strictly increasing")
                if isinstance(b, bool) or int(b) != b or b < 0:
                    raise MasterInputError(
                        f"{p}: sample {count + 1} has buttons {b!r}; give an integer mask >= 0")
                f.write(",".join([repr(t), *(repr(float(v)) for v in q), str(int(b))]) + "\n")
                last = t
                count += 1
        os.replace(tmp, p)
    except BaseException:
        Path(tmp).unlink(missing_ok=True)
        raise
    return count
