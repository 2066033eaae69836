"""A progress bar on stderr for a batch of trials: done / total, elapsed, ETA.

On a terminal one line is rewritten in place (at most every 0.2 s); into a log or a pipe,
one line per finished trial. The ETA is the elapsed time per finished trial times the
trials left (trials of one study take similar times; the first estimate comes with the
first finished trial).
"""

from __future__ import annotations

import sys
import time
from typing import Any, TextIO


def clock(seconds: float) -> str:
    """``1:05:09``, ``5:09`` or ``0:09``."""
    s = round(seconds)
    h, rest = divmod(s, 3600)
    m, s = divmod(rest, 60)
    return f"{h}:{m:02d}:{s:02d}" if h else f"{m}:{s:02d}"


class ProgressBar:
    """Call :meth:`advance` once per finished trial, :meth:`close` at the end."""

    def __init__(self, total: int, stream: TextIO | Any = None, width: int = 24,
                 label: str = "trials", enabled: bool = True) -> None:
        self.total = max(int(total), 0)
        self.stream = stream if stream is not None else sys.stderr
        self.tty = bool(getattr(self.stream, "isatty", lambda: False)())
        self.width = width
        self.label = label
        self.enabled = enabled
        self.done = 0
        self.t0 = time.perf_counter()
        self._last = 0.0
        if enabled and self.tty:
            self._show("")

    def line(self, note: str = "") -> str:
        elapsed = time.perf_counter() - self.t0
        filled = int(self.width * self.done / self.total) if self.total else self.width
        bar = "#" * filled + "." * (self.width - filled)
        eta = (clock(elapsed / self.done * (self.total - self.done)) if self.done else "?")
        text = (f"[{bar}] {self.done}/{self.total} {self.label}  elapsed {clock(elapsed)}  "
                f"ETA {eta}")
        return f"{text}  {note}" if note else text

    def advance(self, note: str = "") -> None:
        self.done += 1
        if not self.enabled:
            return
        now = time.perf_counter()
        if self.tty and self.done < self.total and now - self._last < 0.2:
            return
        self._last = now
        self._show(note)

    def _show(self, note: str) -> None:
        if self.tty:
            self.stream.write("\r\x1b[K" + self.line(note))
        else:
            self.stream.write(self.line(note) + "\n")
        self.stream.flush()

    def close(self) -> None:
        if self.enabled and self.tty:
            self.stream.write("\n")
            self.stream.flush()
