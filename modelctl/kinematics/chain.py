"""Vectorised forward kinematics of any model, for batches of configurations.

Pinocchio evaluates one configuration per call; checking 10^5 configurations (sphere
models, workspace sampling, cross-validation) wants one numpy pass instead. A
:class:`Chain` is read once from a :class:`~modelctl.model.RobotModel` (joint placements,
axes, tree) and then evaluates world placements of all joints, points fixed on a joint's
body, and position Jacobians for an (N, nv) array of configurations. It knows nothing of
any particular robot; tests check it against Pinocchio on every shipped URDF.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
import pinocchio as pin

from modelctl.model import RobotModel


def _rotations(axis: np.ndarray, angle: np.ndarray) -> np.ndarray:
    """Rotation matrices (N, 3, 3) about the unit ``axis`` by ``angle`` (N,) (Rodrigues)."""
    x, y, z = axis
    c, s = np.cos(angle), np.sin(angle)
    v = 1.0 - c
    R = np.empty((angle.shape[0], 3, 3))
    R[:, 0, 0], R[:, 0, 1], R[:, 0, 2] = c + x * x * v, x * y * v - z * s, x * z * v + y * s
    R[:, 1, 0], R[:, 1, 1], R[:, 1, 2] = y * x * v + z * s, c + y * y * v, y * z * v - x * s
    R[:, 2, 0], R[:, 2, 1], R[:, 2, 2] = z * x * v - y * s, z * y * v + x * s, c + z * z * v
    return R


@dataclass(frozen=True)
class Chain:
    """The kinematic tree of a model as arrays (joint 0 is the world, as in Pinocchio)."""

    parents: tuple[int, ...]
    #: placement of joint j in its parent joint's frame
    rotations: np.ndarray       # (nj, 3, 3)
    translations: np.ndarray    # (nj, 3)
    #: unit axis of joint j in its own frame, and whether it is prismatic
    axes: np.ndarray            # (nj, 3)
    prismatic: tuple[bool, ...]
    #: index into q of joint j (-1 for the world)
    q_index: tuple[int, ...]

    @classmethod
    def from_model(cls, model: RobotModel) -> Chain:
        pm = model.pin
        nj = pm.njoints
        rot = np.zeros((nj, 3, 3))
        trans = np.zeros((nj, 3))
        axes = np.zeros((nj, 3))
        prismatic = [False] * nj
        q_index = [-1] * nj
        rot[0] = np.eye(3)
        for j in range(1, nj):
            placement = pm.jointPlacements[j]
            rot[j], trans[j] = placement.rotation, placement.translation
            jmodel = pm.joints[j]
            jdata = jmodel.createData()
            jmodel.calc(jdata, pin.neutral(pm)[jmodel.idx_q: jmodel.idx_q + jmodel.nq])
            S = np.asarray(jdata.S).reshape(6, -1)[:, 0]   # motion subspace: [linear; angular]
            if np.linalg.norm(S[3:]) > 0.5:
                axes[j] = S[3:] / np.linalg.norm(S[3:])
            else:
                axes[j], prismatic[j] = S[:3] / np.linalg.norm(S[:3]), True
            q_index[j] = jmodel.idx_v
        for arr in (rot, trans, axes):
            arr.setflags(write=False)
        return cls(tuple(int(p) for p in pm.parents), rot, trans, axes, tuple(prismatic),
                   tuple(q_index))

    @property
    def njoints(self) -> int:
        return len(self.parents)

    def forward(self, q: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """World rotations (N, nj, 3, 3) and origins (N, nj, 3) of every joint frame."""
        q = np.atleast_2d(np.asarray(q, dtype=float))
        n = q.shape[0]
        R = np.empty((n, self.njoints, 3, 3))
        p = np.empty((n, self.njoints, 3))
        R[:, 0], p[:, 0] = np.eye(3), 0.0
        for j in range(1, self.njoints):
            parent = self.parents[j]
            Rp = R[:, parent]
            # world placement of the joint frame before its own motion
            Rj = Rp @ self.rotations[j]
            pj = p[:, parent] + Rp @ self.translations[j]
            qj = q[:, self.q_index[j]]
            if self.prismatic[j]:
                pj = pj + (Rj @ self.axes[j]) * qj[:, None]
                R[:, j] = Rj
            else:
                R[:, j] = Rj @ _rotations(self.axes[j], qj)
            p[:, j] = pj
        return R, p

    def points(self, q: np.ndarray, joint: int, local: np.ndarray) -> np.ndarray:
        """World positions (N, K, 3) of points ``local`` (K, 3) fixed in joint ``joint``'s frame."""
        R, p = self.forward(q)
        return p[:, joint, None, :] + np.einsum("nij,kj->nki", R[:, joint], local)

    def position_jacobian(self, q: np.ndarray, joint: int, local: np.ndarray) -> np.ndarray:
        """Jacobians (N, 3, nv) of the world position of the point ``local`` (3,) on ``joint``.

        Column of an ancestor joint k: axis_k x (point - origin_k) for a revolute joint,
        axis_k for a prismatic one; zero for joints that do not move the point.
        """
        q = np.atleast_2d(np.asarray(q, dtype=float))
        R, p = self.forward(q)
        point = p[:, joint] + R[:, joint] @ np.asarray(local, dtype=float)
        J = np.zeros((q.shape[0], 3, q.shape[1]))
        k = joint
        while k > 0:
            axis = R[:, k] @ self.axes[k]
            column = axis if self.prismatic[k] else np.cross(axis, point - p[:, k])
            J[:, :, self.q_index[k]] = column
            k = self.parents[k]
        return J

    def frame_point(self, model: RobotModel, frame: int) -> tuple[int, np.ndarray]:
        """(joint, local offset) of a model frame's origin, for :meth:`points`."""
        f = model.pin.frames[frame]
        return int(f.parentJoint), np.array(f.placement.translation)
