"""A fixed-size ring of timed vectors: what the operator saw or did, looked up by time.

Samples arrive at (nearly) the loop's period, so a lookup starts at the index the time
difference predicts and walks a step or two: O(1), no allocation.
"""

from __future__ import annotations

import numpy as np


class TimedRing:
    def __init__(self, capacity: int, width: int) -> None:
        self.n = capacity
        self.t = np.full(capacity, -np.inf)
        self.v = np.zeros((capacity, width))
        self.count = 0

    def push(self, t: float, value: np.ndarray) -> None:
        i = self.count % self.n
        self.t[i] = t
        self.v[i] = value
        self.count += 1

    def index_at(self, t: float) -> int | None:
        """Ring index of the newest sample taken at or before ``t`` (None: none kept)."""
        if self.count == 0:
            return None
        newest = self.count - 1
        oldest = max(0, self.count - self.n)
        t_new = self.t[newest % self.n]
        if t >= t_new:
            return newest % self.n
        if newest == oldest:
            return None
        step = (t_new - self.t[oldest % self.n]) / (newest - oldest)
        j = newest - int((t_new - t) / step) if step > 0 else newest
        j = min(max(j, oldest), newest)
        while j > oldest and self.t[j % self.n] > t:
            j -= 1
        while j < newest and self.t[(j + 1) % self.n] <= t:
            j += 1
        if self.t[j % self.n] > t:
            return None
        return j % self.n

    def at(self, t: float) -> np.ndarray | None:
        i = self.index_at(t)
        return None if i is None else self.v[i]
