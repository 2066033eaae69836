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
