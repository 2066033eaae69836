"""The loop's clocks: the real one and a simulated one the loop advances itself.

With hardware, and in every real-time session (``modelctl teleop --realtime``), the loop
runs on :class:`RealClock` (``time.monotonic``). With a simulated master and the simulated
arm in simulated time everything (the master, the simulated modules on their lockstep
wire, the driver's waits and reply deadlines) reads one :class:`SimClock`: time moves only
when the loop (or a wait) advances it, so a session runs as fast as the computer allows and
the same seed gives the same run, cycle for cycle.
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
    forward at once (never back). Reading it from another thread is safe. Deadlines mean
    nothing here (``realtime`` is False, ``lateness`` 0)."""

    realtime = False

    def __init__(self, start: float = 0.0) -> None:
        self._t = float(start)
        self._lock = threading.Lock()

    def now(self) -> float:
        return self._t

    def sleep(self, seconds: float) -> None:
        if seconds > 0:
            self.sleep_until(self._t + seconds)

    def lateness(self, t: float) -> float:
        """Simulated time is never late."""
        return 0.0

    def sleep_until(self, t: float) -> None:
        with self._lock:
            if t > self._t:
                self._t = float(t)
