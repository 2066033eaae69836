"""One picture of a session: what the view draws at one instant.

A :class:`ViewState` is a flat float64 vector with named slices (:class:`Layout`), so the
live feed can copy a cycle into shared memory with a few slice assignments and the view
process and the replay read it the same way.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from modelctl.loop.teleop import STATUS_NAMES


@dataclass(frozen=True)
class Layout:
    """Sizes: joints ``nv``, guard rules (their names), stations, wires per station."""

    nv: int
    rule_names: tuple[str, ...]
    n_stations: int
    n_wires: int

    @property
    def slices(self) -> dict[str, slice]:
        out: dict[str, slice] = {}
        k = 0
        for name, n in (("t", 1), ("status", 1), ("engaged", 1), ("cycles", 1),
                        ("q_meas", self.nv), ("q_ghost", self.nv), ("tip", 3), ("push", 3),
                        ("margins", len(self.rule_names)), ("standing", self.n_stations),
                        ("cut", self.n_wires)):
            out[name] = slice(k, k + n)
            k += n
        return out

    @property
    def size(self) -> int:
        return max(s.stop for s in self.slices.values())


class ViewState:
    """Named views into one float64 vector of :attr:`Layout.size` (written in place)."""

    def __init__(self, layout: Layout, buffer: np.ndarray | None = None) -> None:
        self.layout = layout
        self.data = np.zeros(layout.size) if buffer is None else buffer
        s = layout.slices
        d = self.data
        self.q_meas = d[s["q_meas"]]
        self.q_ghost = d[s["q_ghost"]]
        self.tip = d[s["tip"]]
        #: the force feedback as the arm feels it (N, world, at the tip; zero: none)
        self.push = d[s["push"]]
        self.margins = d[s["margins"]]
        self.standing = d[s["standing"]]
        self.cut = d[s["cut"]]
        self._scalar = {k: s[k].start for k in ("t", "status", "engaged", "cycles")}

    def _get(self, k: str) -> float:
        return float(self.data[self._scalar[k]])

    def set(self, t: float, status: int, engaged: bool, cycles: int) -> None:
        d, i = self.data, self._scalar
        d[i["t"]], d[i["status"]] = t, status
        d[i["engaged"]], d[i["cycles"]] = (1.0 if engaged else 0.0), cycles

    @property
    def t(self) -> float:
        return self._get("t")

    @property
    def status(self) -> str:
        return STATUS_NAMES[int(self._get("status"))]

    @property
    def engaged(self) -> bool:
        return self._get("engaged") > 0.5

    @property
    def cycles(self) -> int:
        return int(self._get("cycles"))

    def margin(self, rule: str) -> float:
        names = self.layout.rule_names
        return float(self.margins[names.index(rule)]) if rule in names else float("nan")
