"""Fault injection between the stations, on the operator's side (tests, ``--fault-*``).

:class:`FaultShim` stands between the operator's station and its Zenoh publisher (and
between its subscriber and the station, for the arm's state): every message is given a
delivery time, ``now + delay ± jitter`` (uniform), is lost with probability ``loss``,
duplicated with probability ``duplicate`` (the copy 1 ms later), held back with probability
``reorder`` by ``reorder_by`` so that later messages overtake it, and everything is lost
while the link is cut (from ``cut_at`` for ``cut_for`` s after the shim's first message).
The delay applies to both directions, so the clock exchange stays symmetric (the offset
estimate is not biased by it); loss, duplicates, reordering and the cut apply to the
readings. :meth:`pump` delivers what is due. Seeded: the same plan gives the same faults.
"""

from __future__ import annotations

import heapq
import itertools
from collections.abc import Callable
from dataclasses import dataclass
from typing import Any

import numpy as np


@dataclass(frozen=True)
class FaultPlan:
    delay: float = 0.0
    jitter: float = 0.0
    loss: float = 0.0
    duplicate: float = 0.0
    reorder: float = 0.0
    reorder_by: float = 0.005
    cut_at: float | None = None
    cut_for: float = 0.0
    seed: int = 0

    @property
    def active(self) -> bool:
        return bool(self.delay or self.jitter or self.loss or self.duplicate or self.reorder
                    or self.cut_at is not None)


class FaultShim:
    """Delivers messages through ``deliver`` with the faults of ``plan``."""

    def __init__(self, plan: FaultPlan, deliver: Callable[[Any], None],
                 faults: bool = True) -> None:
        self.plan = plan
        self.deliver = deliver
        self.faults = faults
        self.rng = np.random.default_rng(plan.seed)
        self._q: list[tuple[float, int, Any]] = []
        self._n = itertools.count()
        self._t0: float | None = None
        self.sent = self.lost = self.duplicated = self.reordered = self.cut = 0

    def push(self, now: float, message: Any) -> None:
        p = self.plan
        if self._t0 is None:
            self._t0 = now
        due = now + p.delay
        if p.jitter:
            due += p.jitter * (2.0 * self.rng.random() - 1.0)
        if self.faults:
            if p.cut_at is not None and p.cut_at <= now - self._t0 < p.cut_at + p.cut_for:
                self.cut += 1
                return
            if p.loss and self.rng.random() < p.loss:
                self.lost += 1
                return
            if p.reorder and self.rng.random() < p.reorder:
                due += p.reorder_by
                self.reordered += 1
            if p.duplicate and self.rng.random() < p.duplicate:
                heapq.heappush(self._q, (due + 0.001, next(self._n), message))
                self.duplicated += 1
        heapq.heappush(self._q, (max(due, now), next(self._n), message))

    def pump(self, now: float) -> None:
        q = self._q
        while q and q[0][0] <= now:
            _, _, m = heapq.heappop(q)
            self.deliver(m)
            self.sent += 1

    def counts(self) -> dict[str, int]:
        return {"sent": self.sent, "lost": self.lost, "duplicated": self.duplicated,
                "reordered": self.reordered, "cut": self.cut}
