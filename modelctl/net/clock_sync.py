"""The clock offset between the two stations and the one-way delay of the readings.

The stations' clocks are independent (two machines): the operator stamps a reading with
its clock (``t1``), the arm's side notes when it arrived (``t2``, its clock), echoes both
in the next state it sends (at ``t3``), and the operator echoes that state's sequence
number and its arrival time (``t4``, operator clock) in a later reading. From the four
times (the NTP on-wire exchange, RFC 5905 §8):

    offset θ = ((t2 − t1) + (t3 − t4)) / 2      (arm clock − operator clock)
    round trip δ = (t4 − t1) − (t3 − t2)

θ is exact when the two directions take equally long; otherwise it is off by half their
difference, never more than δ/2. Of the last :data:`WINDOW` exchanges the one with the
smallest δ is kept (it suffered the least queueing: the NTP clock filter's choice). Until
one exchange is complete there is no offset (``synced`` is False) and the arm's side does
not judge the age of a reading by its stamp: it holds.

The one-way delay of a reading is then ``t2 − (t1 + θ)``; its jitter is the RFC 3550
(§6.4.1) interarrival jitter J ← J + (|D| − J)/16, D the change of ``t2 − t1`` between
consecutive readings (independent of the offset).
"""

from __future__ import annotations

import math

import numpy as np

#: exchanges the offset filter keeps
WINDOW = 64
#: relative tolerance of the order checks (floating-point rounding)
_EPS = 1e-12
#: one-way delays kept for the median and p99
DELAY_SAMPLES = 4096


class ClockSync:
    """The offset estimate from NTP-style exchanges (see the module docstring)."""

    def __init__(self, window: int = WINDOW) -> None:
        self._theta = np.full(window, math.nan)
        self._delta = np.full(window, math.inf)
        self._k = 0
        self.samples = 0
        self.offset = math.nan
        self.round_trip = math.nan

    @property
    def synced(self) -> bool:
        return self.samples > 0

    def add(self, t1: float, t2: float, t3: float, t4: float) -> bool:
        """One exchange; False (ignored) if its times are not in a possible order."""
        delta = (t4 - t1) - (t3 - t2)
        eps = _EPS * (1.0 + abs(t1) + abs(t2))          # rounding of the sums, not a delay
        if not (math.isfinite(delta) and delta >= -eps and t3 >= t2 - eps
                and t4 >= t1 - eps):
            return False
        delta = max(delta, 0.0)
        theta = ((t2 - t1) + (t3 - t4)) / 2.0
        k = self._k % len(self._theta)
        self._theta[k] = theta
        self._delta[k] = delta
        self._k += 1
        self.samples += 1
        best = int(np.argmin(self._delta))
        self.offset = float(self._theta[best])
        self.round_trip = float(self._delta[best])
        return True


class DelayStats:
    """One-way delays (median, p99) and the RFC 3550 jitter of a stream of readings."""

    def __init__(self, keep: int = DELAY_SAMPLES) -> None:
        self._d = np.full(keep, math.nan)
        self._k = 0
        self.jitter = 0.0
        self.last = math.nan
        self._transit: float | None = None

    def arrival(self, t_send: float, t_recv: float) -> None:
        """A reading sent at ``t_send`` (sender clock) arrived at ``t_recv`` (own clock)."""
        transit = t_recv - t_send
        if self._transit is not None:
            self.jitter += (abs(transit - self._transit) - self.jitter) / 16.0
        self._transit = transit

    def delay(self, d: float) -> None:
        """One estimated one-way delay, s."""
        self.last = d
        self._d[self._k % len(self._d)] = d
        self._k += 1

    def summary(self) -> dict[str, float | int | None]:
        d = self._d[np.isfinite(self._d)]
        if not len(d):
            return {"samples": 0, "median_ms": None, "p99_ms": None, "max_ms": None,
                    "jitter_ms": round(self.jitter * 1e3, 3)}
        return {"samples": int(self._k), "median_ms": round(float(np.median(d)) * 1e3, 3),
                "p99_ms": round(float(np.percentile(d, 99)) * 1e3, 3),
                "max_ms": round(float(d.max()) * 1e3, 3),
                "jitter_ms": round(self.jitter * 1e3, 3)}
