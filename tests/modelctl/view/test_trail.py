"""The tip's trail: the drawn chunks form the polyline of the last points, a suffix of what
was added, and only the chunk being filled is sent again."""

from __future__ import annotations

import numpy as np
from hypothesis import given
from hypothesis import strategies as st

from modelctl.view.trail import MIN_STEP, Trail


class _Handle:
    def __init__(self, scene: _Scene, name: str, segments: np.ndarray) -> None:
        self.scene, self.name, self.segments, self.visible = scene, name, segments, True

    def remove(self) -> None:
        if self.scene.live.get(self.name) is self:
            del self.scene.live[self.name]


class _Scene:
    """Records what a viser scene would hold: the latest object of each name."""

    def __init__(self) -> None:
        self.live: dict[str, _Handle] = {}
        self.sent = 0

    def add_line_segments(self, name: str, points: np.ndarray, colors: object, *,
                          thickness: float, visible: bool) -> _Handle:
        self.sent += len(points)
        h = _Handle(self, name, np.array(points))
        h.visible = visible
        self.live[name] = h
        return h


def _kept(points: list[np.ndarray]) -> list[np.ndarray]:
    out: list[np.ndarray] = []
    for p in points:
        if not out or np.linalg.norm(out[-1] - p) >= MIN_STEP:
            out.append(p)
    return out


@given(st.lists(st.tuples(st.floats(-1, 1), st.floats(-1, 1), st.floats(-1, 1)),
                max_size=200), st.integers(2, 6), st.integers(1, 4))
def test_the_trail_is_the_polyline_of_the_last_points(raw: list[tuple[float, float, float]],
                                                       chunk: int, chunks: int) -> None:
    scene = _Scene()
    trail = Trail(scene, "/trail", (0, 0, 0), chunk=chunk, chunks=chunks)
    pts = [np.array(p) for p in raw]
    for p in pts:
        trail.add(p)
    kept = _kept(pts)
    got = trail.points()
    n = len(got)
    assert n <= trail.capacity + 1
    assert n >= min(len(kept), chunk * chunks + 1)
    if n:
        np.testing.assert_array_equal(got, np.array(kept[-n:]))     # a suffix
    # what the scene holds is that polyline, segment by segment
    drawn = sorted(scene.live.values(), key=lambda h: int(h.name.rsplit("/", 1)[1]))
    assert len(drawn) <= chunks + 1
    segs = np.concatenate([h.segments for h in drawn]) if drawn else np.zeros((0, 2, 3))
    assert len(segs) == max(n - 1, 0)
    if n > 1:
        np.testing.assert_array_equal(segs[:, 0], got[:-1])
        np.testing.assert_array_equal(segs[:, 1], got[1:])


def test_only_the_chunk_being_filled_is_sent_again() -> None:
    scene = _Scene()
    trail = Trail(scene, "/trail", (0, 0, 0), chunk=20, chunks=29)
    for k in range(1000):
        trail.add(np.array([0.01 * k, 0.0, 0.0]))
    # each picture re-sends at most 20 segments, never the 600-point trail
    assert scene.sent <= 1000 * 20
    assert len(trail.points()) >= 581
    trail.reset()
    assert scene.live == {} and len(trail.points()) == 0
    trail.show(False)
    trail.add(np.zeros(3))
    trail.add(np.ones(3))
    assert all(not h.visible for h in scene.live.values())
