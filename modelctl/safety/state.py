"""What the rules need to know about one configuration, computed once per candidate.

:class:`SafetyState` runs the forward kinematics of one configuration (Pinocchio), reads
the placements of the joints that carry spheres or table points, and derives the sphere
centres, the sphere-pair margins and the table points' positions; Jacobians (for the QP)
are computed only when asked. All buffers are allocated once; :meth:`evaluate` writes
into them.
"""

from __future__ import annotations

import numpy as np
import pinocchio as pin

from modelctl.model import RobotModel, Workspace
from modelctl.safety.spheres import SphereModel


class SafetyState:
    """Kinematic quantities of one configuration ``q`` (and the step from ``q_prev``).

    ``points`` holds the sphere centres (first ``n_spheres`` rows, ``centres``) followed
    by the table points (``table_points``), all in world coordinates.
    """

    def __init__(self, model: RobotModel, spheres: SphereModel | None,
                 point_frames: tuple[int, ...] = ()) -> None:
        self.model = model
        self.spheres = spheres
        self.ws: Workspace = model.workspace()
        nv, nj = model.nv, model.pin.njoints
        self.q = np.zeros(nv)
        self.q_prev = np.zeros(nv)
        self.dt = 0.0
        frames = [model.pin.frames[f] for f in point_frames]
        s_joints = spheres.joints if spheres is not None else np.zeros(0, dtype=int)
        s_local = spheres.local if spheres is not None else np.zeros((0, 3))
        self.n_spheres = len(s_joints)
        #: parent joint and homogeneous local position of every point (spheres, then frames)
        self.point_joints = np.concatenate(
            [s_joints, np.array([int(f.parentJoint) for f in frames], dtype=int)])
        local = np.vstack([s_local, np.array([f.placement.translation for f in frames]
                                             ).reshape(-1, 3)])
        self.point_local = np.hstack([local, np.ones((len(local), 1))])
        self._joints = tuple(sorted(j for j in set(self.point_joints.tolist()) if j > 0))
        self.H = np.zeros((nj, 4, 4))
        self.H[:] = np.eye(4)
        # Every point is L_k . (3x4 placement of its joint): with the placements stacked as
        # Ht (4 nj, 3), all points are one product S @ Ht, S (K, 4 nj) holding L_k in the
        # columns of its joint; the pair differences are (D S) @ Ht with D of SphereModel.
        k = len(local)
        self._select = np.zeros((k, 4 * nj))
        for row, (j, lk) in enumerate(zip(self.point_joints, self.point_local, strict=True)):
            self._select[row, 4 * j: 4 * j + 4] = lk
        self._Ht = np.zeros((4 * nj, 3))
        self.points = np.zeros((k, 3))
        self.centres = self.points[: self.n_spheres]
        self.table_points = self.points[self.n_spheres:]
        n_pairs = 0 if spheres is None else len(spheres.pair_i)
        self._pair_select = (spheres.difference @ self._select[: self.n_spheres]
                             if spheres is not None else np.zeros((0, 4 * nj)))
        self.pair_margins = np.zeros(n_pairs)
        self.pair_differences = np.zeros((n_pairs, 3))
        self._jacobians_ready = False
        #: (K, nv) 1 where joint v moves point k (it supports the point's joint)
        self._moves = np.zeros((k, nv))
        for row, j in enumerate(self.point_joints):
            for sj in model.pin.supports[int(j)]:
                if sj > 0:
                    self._moves[row, model.pin.joints[sj].idx_v] = 1.0
        self.point_jacobians = np.zeros((len(local), 3, nv))
        self._velocity_map = model.velocity_map
        if self._velocity_map is not None:
            ext = self._velocity_map.shape[0]
            self._ext = np.zeros((len(local), 3, ext))
            self._moves = np.zeros((k, ext))
            for row, j in enumerate(self.point_joints):
                for sj in model.pin.supports[int(j)]:
                    if sj > 0:
                        self._moves[row, model.pin.joints[sj].idx_vExtended] = 1.0
        self.sphere_jacobians = self.point_jacobians[: self.n_spheres]
        self.table_jacobians = self.point_jacobians[self.n_spheres:]

    def evaluate(self, q: np.ndarray, q_prev: np.ndarray, dt: float) -> SafetyState:
        """Evaluate configuration ``q`` reached from ``q_prev`` in ``dt`` (trusted inputs)."""
        self.q[:] = q
        self.q_prev[:] = q_prev
        self.dt = dt
        q_pin = self.model.to_pinocchio(self.q, self.ws.q_pin)
        pin.forwardKinematics(self.model.pin, self.ws.data, q_pin)
        oMi, H = self.ws.data.oMi, self.H
        for j in self._joints:
            H[j] = oMi[j].homogeneous
        Ht = self._Ht.reshape(-1, 4, 3)
        np.copyto(Ht, H[:, :3, :].transpose(0, 2, 1))
        np.matmul(self._select, self._Ht, out=self.points)
        if self.spheres is not None and len(self.pair_margins):
            # |c_i - c_j| - r_i - r_j - buffer for every checked pair
            diff, d = self.pair_differences, self.pair_margins
            np.matmul(self._pair_select, self._Ht, out=diff)
            np.einsum("ij,ij->i", diff, diff, out=d)
            np.sqrt(d, out=d)
            np.subtract(d, self.spheres.pair_limit, out=d)
        self._jacobians_ready = False
        return self

    def ensure_jacobians(self) -> None:
        """Position Jacobians (3, nv) of every sphere centre and table point (world axes).

        From Pinocchio's joint Jacobians in the WORLD frame (column k: the velocity of the
        point at the world origin, and the angular velocity w_k): for a point c moved by
        joint k, column k is v_k + w_k x c (zero where k does not move the point).
        """
        if self._jacobians_ready:
            return
        J = pin.computeJointJacobians(self.model.pin, self.ws.data,
                                      self.model.to_pinocchio(self.q, self.ws.q_pin))
        v, w, c = J[:3], J[3:], self.points
        # with mimic joints Pinocchio gives one column per joint (mimic ones included): the
        # point Jacobians are built in those columns, then mapped onto the columns of q
        out = self.point_jacobians if self._velocity_map is None else self._ext
        out[:, 0] = v[0] + w[1] * c[:, 2, None] - w[2] * c[:, 1, None]
        out[:, 1] = v[1] + w[2] * c[:, 0, None] - w[0] * c[:, 2, None]
        out[:, 2] = v[2] + w[0] * c[:, 1, None] - w[1] * c[:, 0, None]
        out *= self._moves[:, None, :]
        if self._velocity_map is not None:
            np.matmul(out, self._velocity_map, out=self.point_jacobians)
        self._jacobians_ready = True
