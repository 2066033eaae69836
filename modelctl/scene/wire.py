"""A wire of a station: a straight segment, red (to cut) or black (not to cut)."""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np


@dataclass(frozen=True)
class Wire:
    """``a``, ``b``: the wire's end points in the base frame (m), where the station's
    clamps hold it."""

    station: str
    index: int
    red: bool
    a: np.ndarray
    b: np.ndarray

    @property
    def colour(self) -> str:
        return "red" if self.red else "black"

    @property
    def midpoint(self) -> np.ndarray:
        return (self.a + self.b) / 2.0

    def distance(self, point: np.ndarray) -> float:
        """Distance (m) of ``point`` to the wire (the segment a–b)."""
        ab = self.b - self.a
        t = float(np.clip(np.dot(point - self.a, ab) / np.dot(ab, ab), 0.0, 1.0))
        return float(np.linalg.norm(point - (self.a + t * ab)))
