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

#: configurations per pass of :meth:`Chain.forward` (measured: 2x faster than one pass)
CHUNK = 4096


def _skew(axis: np.ndarray) -> np.ndarray:
    x, y, z = axis
    return np.array([[0.0, -z, y], [z, 0.0, -x], [-y, x, 0.0]])


def _times(R: np.ndarray, M: np.ndarray) -> np.ndarray:
    """R @ M for a stack R (N, 3, 3) and one matrix M (3, 3) or vector (3,), as one gemm."""
    n = R.shape[0]
    out = R.reshape(3 * n, 3) @ M
    return out.reshape(n, 3, 3) if M.ndim == 2 else out.reshape(n, 3)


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
    #: joint j turns by scale[j] q[q_index[j]] + offset[j]: (1, 0) except for mimic joints,
    #: which follow their leader's value (empty: all (1, 0))
    scale: tuple[float, ...] = ()
    offset: tuple[float, ...] = ()

    @classmethod
    def from_model(cls, model: RobotModel) -> Chain:
        pm = model.pin
        nj = pm.njoints
        rot = np.zeros((nj, 3, 3))
        trans = np.zeros((nj, 3))
        axes = np.zeros((nj, 3))
        prismatic = [False] * nj
        q_index = [-1] * nj
        scale, offset = [1.0] * nj, [0.0] * nj
        mimics = {j.name: j.mimic for j in model.urdf.joints if j.mimic is not None}
        rot[0] = np.eye(3)
        for j in range(1, nj):
            placement = pm.jointPlacements[j]
            rot[j], trans[j] = placement.rotation, placement.translation
            jmodel = pm.joints[j]
            jdata = jmodel.createData()
            if jmodel.nv == 0:           # a mimic joint: S = multiplier * its own axis
                _, scale[j], offset[j] = mimics[pm.names[j]]
                jmodel.calc(jdata, pin.neutral(pm))
                S = np.asarray(jdata.S).reshape(6, -1)[:, 0] / scale[j]
            else:
                jmodel.calc(jdata, pin.neutral(pm)[jmodel.idx_q: jmodel.idx_q + jmodel.nq])
                S = np.asarray(jdata.S).reshape(6, -1)[:, 0]   # motion subspace: [lin; ang]
            if np.linalg.norm(S[3:]) > 0.5:
                axes[j] = S[3:] / np.linalg.norm(S[3:])
            else:
                axes[j], prismatic[j] = S[:3] / np.linalg.norm(S[:3]), True
            q_index[j] = jmodel.idx_v
        for arr in (rot, trans, axes):
            arr.setflags(write=False)
        return cls(tuple(int(p) for p in pm.parents), rot, trans, axes, tuple(prismatic),
                   tuple(q_index), tuple(scale), tuple(offset))

    def __post_init__(self) -> None:
        # per joint: placement rotation is the identity; axis index k if the axis is +-e_k
        identity = tuple(bool(np.allclose(r, np.eye(3), atol=0.0)) for r in self.rotations)
        aligned = tuple(int(np.argmax(np.abs(a))) if np.count_nonzero(a) == 1 else -1
                        for a in self.axes)
        object.__setattr__(self, "_identity", identity)
        object.__setattr__(self, "_aligned", aligned)
        n = len(self.parents)
        object.__setattr__(self, "_scale", self.scale or (1.0,) * n)
        object.__setattr__(self, "_offset", self.offset or (0.0,) * n)

    def _value(self, q: np.ndarray, j: int) -> np.ndarray:
        """Joint j's value (N,) for configurations q (N, nv) (mimic joints follow)."""
        qj = q[:, self.q_index[j]]
        if self._scale[j] != 1.0 or self._offset[j] != 0.0:
            qj = self._scale[j] * qj + self._offset[j]
        return qj

    @property
    def njoints(self) -> int:
        return len(self.parents)

    def forward(self, q: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """World rotations (N, nj, 3, 3) and origins (N, nj, 3) of every joint frame.

        A revolute joint about a coordinate axis +-e_k turns two columns of R
        (cos q, sin q mixing); about any other unit axis a it turns R into
        R Rot(a, q) = cos q R + sin q R[a]x + (1 - cos q) (R a) a^T (Rodrigues). Every
        product is either elementwise or one (3N, 3) @ (3, 3) matrix product.
        """
        q = np.atleast_2d(np.asarray(q, dtype=float))
        n = q.shape[0]
        R = np.empty((n, self.njoints, 3, 3))
        p = np.empty((n, self.njoints, 3))
        for start in range(0, n, CHUNK):  # chunks keep the temporaries in cache
            stop = min(n, start + CHUNK)
            self._forward_into(q[start:stop], R[start:stop], p[start:stop])
        return R, p

    def _forward_into(self, q: np.ndarray, R: np.ndarray, p: np.ndarray) -> None:
        R[:, 0], p[:, 0] = np.eye(3), 0.0
        for j in range(1, self.njoints):
            parent = self.parents[j]
            Rp = R[:, parent]
            # joint frame before its own motion; most URDF placements have no rotation
            Rj = Rp if self._identity[j] else _times(Rp, self.rotations[j])
            pj = p[:, parent] + _times(Rp, self.translations[j])
            qj = self._value(q, j)
            axis = self.axes[j]
            if self.prismatic[j]:
                pj += _times(Rj, axis) * qj[:, None]
                R[:, j] = Rj
            elif self._aligned[j] >= 0:
                # about +-e_k only the other two columns turn: (a, b) = (k+1, k+2) mod 3
                k = self._aligned[j]
                a, b = (k + 1) % 3, (k + 2) % 3
                c = np.cos(qj)[:, None]
                s = np.sin(qj)[:, None] * np.sign(axis[k])
                col_a, col_b = Rj[:, :, a], Rj[:, :, b]
                out = R[:, j]
                out[:, :, k] = Rj[:, :, k]
                out[:, :, a] = c * col_a + s * col_b
                out[:, :, b] = c * col_b - s * col_a
            else:
                c3, s3 = np.cos(qj)[:, None, None], np.sin(qj)[:, None, None]
                Ra = _times(Rj, axis)
                R[:, j] = c3 * Rj + s3 * _times(Rj, _skew(axis)) \
                    + (1.0 - c3) * (Ra[:, :, None] * axis[None, None, :])
            p[:, j] = pj

    def stacked_into(self, q: np.ndarray, out: np.ndarray) -> np.ndarray:
        """Joint placements of configurations q (n, nv) in component-major layout.

        ``out`` (nj, 4, 3, n): out[j, m] is column m of joint j's world rotation for
        m < 3 and its origin for m = 3, each a (3, n) block. Every operation then works on
        contiguous rows of n numbers, and ``out.reshape(4 nj, 3 n)`` is the stacked
        placement matrix Ht that turns points into one matrix product. Meant for chunks
        of a few thousand configurations that stay in cache.
        """
        out[0] = 0.0
        for m in range(3):
            out[0, m, m] = 1.0
        for j in range(1, self.njoints):
            parent = out[self.parents[j]]
            if self._identity[j]:
                base = parent[:3]
            else:
                base = np.einsum("lm,lcn->mcn", self.rotations[j], parent[:3])
            origin = out[j, 3]
            origin[:] = parent[3]
            for l_, t in enumerate(self.translations[j]):
                if t != 0.0:
                    origin += t * parent[l_]
            qj = self._value(q, j)
            axis = self.axes[j]
            if self.prismatic[j]:
                out[j, :3] = base
                origin += qj * np.einsum("l,lcn->cn", axis, base)
            elif self._aligned[j] >= 0:
                k = self._aligned[j]
                a, b = (k + 1) % 3, (k + 2) % 3
                c, sn = np.cos(qj), np.sin(qj) * np.sign(axis[k])
                out[j, k] = base[k]
                np.multiply(base[a], c, out=out[j, a])
                out[j, a] += sn * base[b]
                np.multiply(base[b], c, out=out[j, b])
                out[j, b] -= sn * base[a]
            else:
                c, sn = np.cos(qj), np.sin(qj)
                along = np.einsum("l,lcn->cn", axis, base)       # R a
                turned = np.einsum("lm,lcn->mcn", _skew(axis), base)
                out[j, :3] = c * base + sn * turned + (1.0 - c) * (
                    axis[:, None, None] * along[None])
        return out

    @staticmethod
    def points_from(R: np.ndarray, p: np.ndarray, joint: int, local: np.ndarray) -> np.ndarray:
        """Like :meth:`points`, from placements already computed by :meth:`forward`."""
        local = np.asarray(local, dtype=float)
        n, k = R.shape[0], local.shape[0]
        rotated = (R[:, joint].reshape(3 * n, 3) @ local.T).reshape(n, 3, k)
        return p[:, joint, None, :] + rotated.transpose(0, 2, 1)

    def points(self, q: np.ndarray, joint: int, local: np.ndarray) -> np.ndarray:
        """World positions (N, K, 3) of points ``local`` (K, 3) fixed in joint ``joint``'s frame."""
        R, p = self.forward(q)
        return self.points_from(R, p, joint, local)

    def jacobian_from(self, R: np.ndarray, p: np.ndarray, joint: int,
                      local: np.ndarray, nv: int) -> np.ndarray:
        """Like :meth:`position_jacobian`, from placements already computed by :meth:`forward`."""
        point = p[:, joint] + _times(R[:, joint], np.asarray(local, dtype=float))
        J = np.zeros((R.shape[0], 3, nv))
        k = joint
        while k > 0:
            axis = _times(R[:, k], self.axes[k])
            column = axis if self.prismatic[k] else np.cross(axis, point - p[:, k])
            J[:, :, self.q_index[k]] += self._scale[k] * column
            k = self.parents[k]
        return J

    def position_jacobian(self, q: np.ndarray, joint: int, local: np.ndarray) -> np.ndarray:
        """Jacobians (N, 3, nv) of the world position of the point ``local`` (3,) on ``joint``.

        Column of an ancestor joint k: axis_k x (point - origin_k) for a revolute joint,
        axis_k for a prismatic one; zero for joints that do not move the point.
        """
        q = np.atleast_2d(np.asarray(q, dtype=float))
        R, p = self.forward(q)
        return self.jacobian_from(R, p, joint, local, q.shape[1])

    def frame_point(self, model: RobotModel, frame: int) -> tuple[int, np.ndarray]:
        """(joint, local offset) of a model frame's origin, for :meth:`points`."""
        f = model.pin.frames[frame]
        return int(f.parentJoint), np.array(f.placement.translation)
