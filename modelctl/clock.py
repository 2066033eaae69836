"""The loop's clocks: the real one and a simulated one the loop advances itself.

With hardware the loop runs on :class:`RealClock` (``time.monotonic``). With a simulated
master and the simulated arm everything (the master, the simulated modules, the driver's
waits) reads one :class:`SimClock`: time moves only when the loop (or a wait) advances it,
so a session runs as fast as the computer allows and the same seed gives the same run,
cycle for cycle.
"""

from __future__ import annotations

import threading
import time


class RealClock:
    """Wall-clock time (``time.monotonic``); ``sleep_until`` sleeps."""

    realtime = True

    def now(self) -> float:
        return time.monotonic()

    def sleep(self, seconds: float) -> None:
        if seconds > 0:
            time.sleep(seconds)

    def sleep_until(self, t: float) -> None:
        self.sleep(t - time.monotonic())

    def lateness(self, t: float) -> float:
        """How far past ``t`` the clock is now, s (negative: early)."""
        return time.monotonic() - t


class SimClock:
    """Simulated time: ``now()`` is the time set last; ``sleep`` and ``sleep_until`` move it
    forward at once (never back). Reading it from another thread is safe.

    ``pace`` > 0 also waits in real time (``pace`` = 1: as fast as the wall clock), so that
    a simulated session can be watched (``modelctl teleop --realtime``).
    """

    def __init__(self, start: float = 0.0, pace: float = 0.0) -> None:
        self._t = float(start)
        self.pace = float(pace)
        self._lock = threading.Lock()
        self._wall0 = time.monotonic()
        self._sim0 = self._t

    @property
    def realtime(self) -> bool:
        """Paced at wall-clock speed: then deadlines mean what they say."""
        return self.pace > 0

    def now(self) -> float:
        return self._t

    def sleep(self, seconds: float) -> None:
        if seconds > 0:
            self.sleep_until(self._t + seconds)

    def lateness(self, t: float) -> float:
        """Paced: how far the wall clock is past the moment that stands for ``t``; unpaced
        simulated time is never late."""
        if self.pace <= 0:
            return 0.0
        return time.monotonic() - (self._wall0 + (t - self._sim0) / self.pace)

    def sleep_until(self, t: float) -> None:
        with self._lock:
            if t > self._t:
                self._t = float(t)
        if self.pace > 0:
            wall_due = self._wall0 + (self._t - self._sim0) / self.pace
            delay = wall_due - time.monotonic()
            if delay > 0:
                time.sleep(delay)
