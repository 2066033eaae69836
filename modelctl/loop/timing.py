"""Per-cycle timing of the loop: compute time, critical path, whole cycle, period jitter,
missed deadlines.

- compute: master read to the command handed to the driver (strategy, smoothing, guard);
- critical: master read to the arm's replies in (the frames on the bus included);
- cycle: master read to the end of the cycle's last bookkeeping (log row, observers,
  watchers, the monitor's reports): what the deadline covers;
- period jitter: |start − previous start − period| of the cycles' start times.

Preallocated (one float per cycle in a growing block list); nothing is allocated per
cycle except when a block fills (every 65,536 cycles).
"""

from __future__ import annotations

import numpy as np

_BLOCK = 1 << 16


class CycleTiming:
    def __init__(self) -> None:
        self._compute: list[np.ndarray] = [np.empty(_BLOCK)]
        self._critical: list[np.ndarray] = [np.empty(_BLOCK)]
        self._cycle: list[np.ndarray] = [np.empty(_BLOCK)]
        self._period: list[np.ndarray] = [np.empty(_BLOCK)]
        self._n = 0
        self.deadline_misses = 0
        self.consecutive_misses = 0
        self._last_start: float | None = None

    def record(self, start: float, compute_s: float, critical_s: float, cycle_s: float,
               missed: int) -> None:
        """One cycle; ``missed``: the deadlines it missed (the period boundaries it ran
        past; 0: on time)."""
        k = self._n % _BLOCK
        if k == 0 and self._n:
            for blocks in (self._compute, self._critical, self._cycle, self._period):
                blocks.append(np.empty(_BLOCK))
        self._compute[-1][k] = compute_s
        self._critical[-1][k] = critical_s
        self._cycle[-1][k] = cycle_s
        self._period[-1][k] = np.nan if self._last_start is None else start - self._last_start
        self._last_start = start
        self._n += 1
        if missed:
            self.deadline_misses += missed
            self.consecutive_misses += missed
        else:
            self.consecutive_misses = 0

    def _all(self, blocks: list[np.ndarray]) -> np.ndarray:
        if not self._n:
            return np.zeros(0)
        full = np.concatenate(blocks)
        return full[: self._n]

    @property
    def compute_s(self) -> np.ndarray:
        return self._all(self._compute)

    def summary(self, period: float) -> dict[str, object]:
        c = self.compute_s * 1e6
        p = self._all(self._period)
        p = p[np.isfinite(p)]
        def stats(x: np.ndarray) -> dict[str, float | None]:
            if not len(x):
                return {"median": None, "p99": None, "max": None}
            return {"median": float(np.median(x)), "p99": float(np.percentile(x, 99)),
                    "max": float(x.max())}
        jitter = np.abs(p - period) * 1e6 if len(p) else p
        return {"cycle_compute_us": stats(c),
                "cycle_critical_us": stats(self._all(self._critical) * 1e6),
                "cycle_us": stats(self._all(self._cycle) * 1e6),
                "period_jitter_us": stats(jitter),
                "deadline_misses": self.deadline_misses}
