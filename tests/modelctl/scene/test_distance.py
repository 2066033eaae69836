"""The compiled point-to-box distances, against a closest-point construction."""

from __future__ import annotations

import numpy as np
from hypothesis import given, settings
from hypothesis import strategies as st
from scipy.spatial.transform import Rotation

from modelctl.scene.distance import box_margins, pack_boxes
from modelctl.scene.obstacle import Box


def closest_point_distance(p: np.ndarray, box: Box) -> float:
    """Independent: clamp the point into the box (its frame) for outside points; inside,
    the depth is the smallest distance to a face."""
    R, c, h = box.pose[:3, :3], box.pose[:3, 3], box.half
    local = R.T @ (p - c)
    q = np.clip(local, -h, h)
    if np.any(np.abs(local) > h):
        return float(np.linalg.norm(local - q))
    return -float(np.min(h - np.abs(local)))


def random_box(seed: int) -> Box:
    rng = np.random.default_rng(seed)
    pose = np.eye(4)
    pose[:3, :3] = Rotation.random(random_state=seed).as_matrix()
    pose[:3, 3] = rng.normal(size=3) * 0.3
    return Box(f"b{seed}", pose, rng.uniform(0.02, 0.4, 3))


@settings(max_examples=60, deadline=None)
@given(st.integers(0, 10_000), st.lists(st.floats(-0.8, 0.8), min_size=3, max_size=3),
       st.floats(0.0, 0.1))
def test_margins_and_gradients(seed, point, radius):
    boxes = [random_box(seed), random_box(seed + 1)]
    p = np.array([point])
    m, n, b = np.zeros(1), np.zeros((1, 3)), np.zeros(1, dtype=np.int64)
    low = box_margins(p, np.array([0]), np.array([radius]), pack_boxes(boxes), m, n, b)
    ref = [closest_point_distance(p[0], bx) for bx in boxes]
    assert abs(m[0] - (min(ref) - radius)) < 1e-12 and low == m[0]
    assert int(b[0]) == int(np.argmin(ref))
    # the gradient is a unit vector along which the distance grows at rate 1 (off the
    # medial surfaces, where the nearest face changes)
    assert abs(np.linalg.norm(n[0]) - 1.0) < 1e-9
    eps = 1e-6
    grown = closest_point_distance(p[0] + eps * n[0], boxes[int(b[0])])
    if abs(ref[int(b[0])]) > 1e-3:
        assert abs((grown - ref[int(b[0])]) / eps - 1.0) < 1e-3
