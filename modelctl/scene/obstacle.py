"""A static obstacle of the scene: a box with a pose in the arm's base frame."""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np


@dataclass(frozen=True)
class Box:
    """A box obstacle. ``pose``: 4×4 homogeneous transform of the box centre in the base
    frame (m); ``size``: full edge lengths along the box's own x, y, z (m)."""

    name: str
    pose: np.ndarray
    size: np.ndarray

    def __post_init__(self) -> None:
        pose = np.array(self.pose, dtype=float)
        size = np.array(self.size, dtype=float)
        if pose.shape != (4, 4) or not np.isfinite(pose).all():
            raise ValueError(f"box {self.name!r}: pose must be a finite 4x4 transform")
        if size.shape != (3,) or not (np.isfinite(size).all() and (size > 0).all()):
            raise ValueError(f"box {self.name!r}: size must be three positive lengths (m)")
        pose.setflags(write=False)
        size.setflags(write=False)
        object.__setattr__(self, "pose", pose)
        object.__setattr__(self, "size", size)

    @property
    def half(self) -> np.ndarray:
        return self.size / 2.0

    def signed_distance(self, points: np.ndarray) -> np.ndarray:
        """Signed distance (m) of world points (N, 3) to the box surface: negative inside
        (the depth), positive outside."""
        R, c = self.pose[:3, :3], self.pose[:3, 3]
        local = (np.asarray(points, dtype=float).reshape(-1, 3) - c) @ R
        d = np.abs(local) - self.half
        outside = np.linalg.norm(np.maximum(d, 0.0), axis=1)
        inside = np.minimum(d.max(axis=1), 0.0)
        return outside + inside

    def closest(self, points: np.ndarray, distance: np.ndarray, normal: np.ndarray) -> None:
        """For world points (N, 3): the signed distance (N,) and the unit gradient of it
        (N, 3), the direction in which a point leaves the box fastest, written into
        ``distance`` and ``normal``. Outside, the gradient points from the closest surface
        point to the point; inside, along the normal of the nearest face."""
        R, c, half = self.pose[:3, :3], self.pose[:3, 3], self.half
        local = (points - c) @ R
        d = np.abs(local) - half
        out = np.maximum(d, 0.0)
        dist_out = np.linalg.norm(out, axis=1)
        inside = dist_out == 0.0
        # outside: gradient = sign(local) * out / |out|
        g = np.sign(local) * out
        with np.errstate(invalid="ignore", divide="ignore"):
            g = np.where(inside[:, None], 0.0, g / np.where(inside, 1.0, dist_out)[:, None])
        if inside.any():
            k = np.argmax(d[inside], axis=1)
            gi = np.zeros((int(inside.sum()), 3))
            gi[np.arange(len(k)), k] = np.sign(local[inside][np.arange(len(k)), k])
            g[inside] = gi
        distance[:] = np.where(inside, d.max(axis=1), dist_out)
        normal[:] = g @ R.T
