"""A wire station as an obstacle of the safety guard (one :class:`StationRule` each).

Through the Rule seam of ``modelctl.safety.rules``: every sphere of a moving link of the
sphere model (§8.2) keeps ``margin`` from each of the station's boxes (signed distance of
the centre minus the radius), and so does each point of the table rule (the cutter tip).
The wires are not obstacles: the cutter must reach them. A station knocked over stays an
obstacle where it stood (nobody knows where it fell; the bus monitor keeps judging it too).
"""

from __future__ import annotations

import numpy as np

from modelctl.safety.rules.base import Rule
from modelctl.safety.spheres import SphereModel
from modelctl.safety.state import SafetyState
from modelctl.safety.verdict import Status
from modelctl.scene.distance import box_margins, pack_boxes
from modelctl.scene.station import Station


class StationRule(Rule):
    """Keep the arm ``margin`` (m) clear of ``station``'s plate and clamps."""

    status = Status.REJECTED_RULE

    def __init__(self, station: Station, spheres: SphereModel, n_points: int,
                 margin: float) -> None:
        self.station = station
        self.name = f"station:{station.name}"
        self.margin_m = margin
        moving = np.flatnonzero(spheres.moving)
        # rows of state.points: the moving spheres, then every table point
        self._rows = np.concatenate([moving, spheres.size + np.arange(n_points)]).astype(int)
        self._radius = np.concatenate([spheres.radii[moving], np.zeros(n_points)]) + margin
        self.rows = len(self._rows)
        self._names = tuple(spheres.names[k] for k in moving) + tuple(
            f"point {k}" for k in range(n_points))
        self._boxes = pack_boxes(station.boxes)
        self._m = np.empty(self.rows)
        self._n = np.empty((self.rows, 3))
        self._box = np.zeros(self.rows, dtype=np.int64)
        self._min = np.inf

    def _evaluate(self, state: SafetyState) -> np.ndarray:
        self._min = box_margins(state.points, self._rows, self._radius, self._boxes,
                                self._m, self._n, self._box)
        return self._m

    def margin(self, state: SafetyState) -> float:
        self._evaluate(state)
        return float(self._min)

    def detail(self, state: SafetyState) -> str:
        m = self._evaluate(state)
        k = int(np.argmin(m))
        b = int(self._box[k])
        return (f"{self._names[k]} {m[k] + self.margin_m:.4f} m from "
                f"{self.station.boxes[b].name} (keep {self.margin_m:.4f} m)")

    def pair(self, state: SafetyState) -> str | None:
        m = self._evaluate(state)
        k = int(np.argmin(m))
        box = self.station.boxes[int(self._box[k])]
        return f"{self._names[k].split('/')[0]}-{box.name}"

    def linearize(self, state: SafetyState, G: np.ndarray, h: np.ndarray, tighten: float
                  ) -> None:
        # margin_k + n_k . J_k dq >= tighten  <=>  -(n_k J_k) dq <= margin_k - tighten
        m = self._evaluate(state)
        state.ensure_jacobians()
        J = state.point_jacobians[self._rows]
        np.einsum("ki,kij->kj", self._n, J, out=G)
        np.negative(G, out=G)
        np.subtract(m, tighten, out=h)
