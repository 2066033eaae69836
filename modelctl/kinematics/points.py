"""World positions of a few fixed frames (the cutter tip, say) on compiled kinematics.

The loop needs the measured cutter tip every cycle (the task, the operator's eyes, the
log). Pinocchio's ``forwardKinematics`` is fast, but reading a frame back through its
Python binding costs tens of microseconds on a cold cache; :class:`FramePoints` evaluates
the frames' origins with the compiled forward kinematics of :mod:`modelctl.safety.kernels`
(a few microseconds): each frame is a point fixed on its parent joint.
"""

from __future__ import annotations

from collections.abc import Sequence

import numpy as np

from modelctl.kinematics.chain import Chain
from modelctl.model import RobotModel
from modelctl.safety import kernels


class FramePoints:
    """Origins of the frames ``frame_ids`` (Pinocchio frame indices) of ``model``."""

    def __init__(self, model: RobotModel, frame_ids: Sequence[int]) -> None:
        frames = [model.pin.frames[f] for f in frame_ids]
        joints = np.array([int(f.parentJoint) for f in frames], dtype=float)
        local = np.array([f.placement.translation for f in frames]).reshape(-1, 3)
        self._chain = kernels.pack_chain(Chain.from_model(model))
        self._points = kernels.pack_points(joints, local)
        self._pairs = kernels.pack_pairs(np.zeros(0), np.zeros(0), np.zeros(0))
        self._H = np.zeros((model.pin.njoints, 12))
        #: the frames' world positions after :meth:`evaluate`, (k, 3), reused
        self.world = np.zeros((len(frames), 3))
        self._diffs = np.zeros((0, 3))
        self._margins = np.zeros(0)

    def evaluate(self, q: np.ndarray) -> np.ndarray:
        """The frames' world positions at joint values ``q`` (a reused (k, 3) array)."""
        kernels.evaluate(q, self._chain, self._points, self._pairs, self._H, self.world,
                         self._diffs, self._margins)
        return self.world
