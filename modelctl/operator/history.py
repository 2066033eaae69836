"""A fixed-size ring of timed rows: what the operator saw or did, looked up by time.

Samples arrive at (nearly) the loop's period, so a lookup starts at the index the time
difference predicts and walks a step or two: O(1), no allocation; a :class:`Follower`
answers lookups at non-decreasing times (a fixed delay behind the newest sample) by walking
on from its last answer, cheaper still, with the same answers. Times and rows are
plain Python objects (a row is a tuple of floats, kept as given: never change one after
pushing it), which the per-cycle arithmetic of the operator reads faster than numpy
elements.
"""

from __future__ import annotations

import math
from collections.abc import Sequence


class TimedRing:
    def __init__(self, capacity: int, width: int) -> None:
        self.n = capacity
        self.width = width
        self.t: list[float] = [-math.inf] * capacity
        self.v: list[Sequence[float] | None] = [None] * capacity
        self.count = 0
        #: the times pushed never decreased (what a :class:`Follower` relies on)
        self.ordered = True

    def push(self, t: float, value: Sequence[float]) -> None:
        """Keep ``value`` (``width`` floats; the ring keeps the object itself) as seen at
        ``t`` (times non-decreasing)."""
        if len(value) != self.width:
            raise ValueError(f"a row of {self.width} values expected, got {len(value)}")
        i = self.count % self.n
        if self.count and not t >= self.t[(self.count - 1) % self.n]:
            self.ordered = False
        self.t[i] = t
        self.v[i] = value
        self.count += 1

    def index_at(self, t: float) -> int | None:
        """Ring index of the newest sample taken at or before ``t`` (None: none kept)."""
        count = self.count
        if count == 0:
            return None
        n = self.n
        times = self.t
        newest = count - 1
        oldest = max(0, count - n)
        t_new = times[newest % n]
        if t >= t_new:
            return newest % n
        if newest == oldest:
            return None
        step = (t_new - times[oldest % n]) / (newest - oldest)
        j = newest - int((t_new - t) / step) if step > 0 else newest
        j = min(max(j, oldest), newest)
        while j > oldest and times[j % n] > t:
            j -= 1
        while j < newest and times[(j + 1) % n] <= t:
            j += 1
        if times[j % n] > t:
            return None
        return j % n

    def at(self, t: float) -> Sequence[float] | None:
        """The newest row taken at or before ``t`` (None: none kept)."""
        i = self.index_at(t)
        return None if i is None else self.v[i]


class Follower:
    """Lookups in ``ring`` at non-decreasing times: the answers of :meth:`TimedRing.at`,
    found by walking on from the previous answer (a step per sample pushed since). A time
    earlier than the previous one, or a ring whose times ever decreased, is looked up by
    :meth:`TimedRing.at` itself."""

    def __init__(self, ring: TimedRing) -> None:
        self.ring = ring
        self._t = -math.inf
        self._j = -1                     # sample number (not ring index) of the last answer

    def at(self, t: float) -> Sequence[float] | None:
        ring = self.ring
        if not (t >= self._t and ring.ordered):
            return ring.at(t)
        count = ring.count
        if count == 0:
            return None
        n = ring.n
        times = ring.t
        newest = count - 1
        if t >= times[newest % n]:
            j = newest
        else:
            oldest = count - n if count > n else 0
            j = self._j if self._j > oldest else oldest
            if times[j % n] > t:         # only when j is the oldest kept: nothing this old
                return None
            stop = min(newest, j + 8)
            while j < stop and times[(j + 1) % n] <= t:
                j += 1
            if j == stop and j < newest and times[(j + 1) % n] <= t:
                i = ring.index_at(t)     # not asked for a while: the ring's own lookup
                assert i is not None     # (times[j] <= t)
                j = newest - (newest - i) % n
        self._t = t
        self._j = j
        return ring.v[j % n]
