"""What the rules need to know about one configuration, computed once per candidate.

:class:`SafetyState` runs the forward kinematics of one configuration, derives the world
positions of the sphere centres and the table points and every sphere pair's margin, in
one compiled call (:mod:`.kernels`); Jacobians (for the QP) are computed only when asked,
in another. All buffers are allocated once; :meth:`evaluate` writes into them.
"""

from __future__ import annotations

import numpy as np
import pinocchio as pin

from modelctl.kinematics.chain import Chain
from modelctl.model import RobotModel, Workspace
from modelctl.safety import kernels
from modelctl.safety.spheres import SphereModel


class SafetyState:
    """Kinematic quantities of one configuration ``q`` (and the step from ``q_prev``).

    ``points`` holds the sphere centres (first ``n_spheres`` rows, ``centres``) followed
    by the table points (``table_points``), all in world coordinates; ``pair_margins``
    and ``pair_differences`` (c_i - c_j) hold every checked sphere pair, ``worst_pair``
    the index of the smallest margin (-1 without pairs). ``ws`` is a Pinocchio workspace
    of the model for rules that want one; :meth:`evaluate` does not fill it.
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
        #: parent joint and local position of every point (spheres, then frames)
        self.point_joints = np.concatenate(
            [s_joints, np.array([int(f.parentJoint) for f in frames], dtype=int)])
        self.point_local = np.vstack([s_local, np.array([f.placement.translation for f in frames]
                                                        ).reshape(-1, 3)])
        k = len(self.point_joints)
        self._chain = kernels.pack_chain(Chain.from_model(model))
        self._points = kernels.pack_points(self.point_joints, self.point_local)
        self._pairs = (kernels.pack_pairs(spheres.pair_i, spheres.pair_j, spheres.pair_limit)
                       if spheres is not None else np.zeros((0, 3)))
        #: world placements of the joints: rotation row-major (0-8), origin (9-11)
        self.placements = np.zeros((nj, 12))
        self.points = np.zeros((k, 3))
        self.centres = self.points[: self.n_spheres]
        self.table_points = self.points[self.n_spheres:]
        n_pairs = len(self._pairs)
        self.pair_margins = np.zeros(n_pairs)
        self.pair_differences = np.zeros((n_pairs, 3))
        self.worst_pair = -1
        self._jacobians_ready = False
        self.point_jacobians = np.zeros((k, 3, nv))
        # with mimic joints the point Jacobians come from Pinocchio (one column per joint,
        # mimic ones included, mapped onto the columns of q); else from the compiled kernel
        self._velocity_map = model.velocity_map
        if self._velocity_map is not None:
            ext = self._velocity_map.shape[0]
            self._ext = np.zeros((k, 3, ext))
            self._moves = np.zeros((k, ext))
            for row, j in enumerate(self.point_joints):
                for sj in model.pin.supports[int(j)]:
                    if sj > 0:
                        self._moves[row, model.pin.joints[sj].idx_vExtended] = 1.0
        self.sphere_jacobians = self.point_jacobians[: self.n_spheres]
        self.table_jacobians = self.point_jacobians[self.n_spheres:]

    @property
    def pair_table(self) -> np.ndarray:
        """(P, 3): the two sphere indices and r_i + r_j + buffer of every checked pair."""
        return self._pairs

    def evaluate(self, q: np.ndarray, q_prev: np.ndarray, dt: float) -> SafetyState:
        """Evaluate configuration ``q`` reached from ``q_prev`` in ``dt`` (trusted inputs)."""
        self.q[:] = q
        self.q_prev[:] = q_prev
        self.dt = dt
        self.worst_pair = kernels.evaluate(self.q, self._chain, self._points, self._pairs,
                                           self.placements, self.points,
                                           self.pair_differences, self.pair_margins)
        self._jacobians_ready = False
        return self

    def copy_from(self, other: SafetyState) -> None:
        """Take over ``other``'s evaluated configuration (same model and points)."""
        self.q[:] = other.q
        self.q_prev[:] = other.q_prev
        self.dt = other.dt
        self.placements[:] = other.placements
        self.points[:] = other.points
        self.pair_margins[:] = other.pair_margins
        self.pair_differences[:] = other.pair_differences
        self.worst_pair = other.worst_pair
        self._jacobians_ready = False

    def ensure_jacobians(self) -> None:
        """Position Jacobians (3, nv) of every sphere centre and table point (world axes).

        For a point x moved by joint k: column k is a_k x (x - o_k) for a revolute joint,
        a_k for a prismatic one, with a_k and o_k joint k's world axis and origin (zero
        where k does not move the point); :func:`.kernels.point_jacobians`.
        """
        if self._jacobians_ready:
            return
        if self._velocity_map is None:
            kernels.point_jacobians(self._chain, self._points, self.placements, self.points,
                                    self.point_jacobians)
            self._jacobians_ready = True
            return
        J = pin.computeJointJacobians(self.model.pin, self.ws.data,
                                      self.model.to_pinocchio(self.q, self.ws.q_pin))
        v, w, c = J[:3], J[3:], self.points
        # with mimic joints Pinocchio gives one column per joint (mimic ones included): the
        # point Jacobians are built in those columns, then mapped onto the columns of q
        out = self._ext
        out[:, 0] = v[0] + w[1] * c[:, 2, None] - w[2] * c[:, 1, None]
        out[:, 1] = v[1] + w[2] * c[:, 0, None] - w[0] * c[:, 2, None]
        out[:, 2] = v[2] + w[0] * c[:, 1, None] - w[1] * c[:, 0, None]
        out *= self._moves[:, None, :]
        np.matmul(out, self._velocity_map, out=self.point_jacobians)
        self._jacobians_ready = True
