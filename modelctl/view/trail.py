"""The cutter tip's trail: a polyline of the last points, drawn in chunks.

Each picture re-sends only the chunk being filled (at most :attr:`Trail.chunk` points), not
the whole trail: the browser rebuilds one small line object per picture. A full chunk is
kept as it is; the oldest chunk is removed when there are more than :attr:`Trail.chunks`.
"""

from __future__ import annotations

from collections import deque
from typing import Any

import numpy as np

#: a new point is kept only this far (m) from the last one
MIN_STEP = 1e-3


class Trail:
    def __init__(self, scene: Any, name: str, colour: tuple[int, int, int],
                 chunk: int = 20, chunks: int = 30, thickness: float = 0.003) -> None:
        self._scene = scene
        self._name = name
        self._colour = colour
        self._thickness = thickness
        self.chunk = chunk
        self.chunks = chunks
        self._done: deque[tuple[Any, np.ndarray]] = deque()   # full chunks, oldest first
        self._current = np.zeros((chunk + 1, 3))              # starts at the last point
        self._n = 0
        self._handle: Any = None
        self._serial = 0
        self.visible = True

    @property
    def capacity(self) -> int:
        """Points kept at most."""
        return self.chunk * (self.chunks + 1)

    def points(self) -> np.ndarray:
        """The polyline as drawn (oldest first), (N, 3)."""
        parts = [p[:-1] for _h, p in self._done]          # each full chunk ends where the
        parts.append(self._current[: self._n])             # next begins
        return np.concatenate(parts) if parts else np.zeros((0, 3))

    def add(self, p: np.ndarray) -> None:
        n = self._n
        if n and np.linalg.norm(self._current[n - 1] - p) < MIN_STEP:
            return
        self._current[n] = p
        self._n = n + 1
        self._draw_current()
        if self._n == self.chunk + 1:                      # full: keep it, start the next
            self._done.append((self._handle, self._current.copy()))
            self._handle = None
            self._serial += 1
            self._current[0] = p
            self._n = 1
            while len(self._done) > self.chunks:
                h, _p = self._done.popleft()
                h.remove()

    def reset(self, points: np.ndarray | None = None) -> None:
        """Empty the trail, then add ``points`` (N, 3), oldest first."""
        for h, _p in self._done:
            h.remove()
        self._done.clear()
        if self._handle is not None:
            self._handle.remove()
            self._handle = None
        self._n = 0
        if points is not None:
            for p in points[-self.capacity:]:
                self.add(p)

    def show(self, on: bool) -> None:
        self.visible = on
        for h, _p in self._done:
            h.visible = on
        if self._handle is not None:
            self._handle.visible = on

    def _draw_current(self) -> None:
        n = self._n
        if n < 2:
            return
        seg = np.stack([self._current[: n - 1], self._current[1:n]], axis=1)
        self._handle = self._scene.add_line_segments(
            f"{self._name}/{self._serial}", seg, self._colour, thickness=self._thickness,
            visible=self.visible)
