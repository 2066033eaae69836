"""Position Jacobians of arbitrary world points (coal's witness points), mimic joints included.

:class:`~modelctl.safety.state.SafetyState` has the Jacobians of the points it knows in
advance (sphere centres, table points). The exact-pair rule
(:mod:`.rules.exact_pairs`) needs them at points found each cycle (the nearest points of
two collision geometries), so this computes them from Pinocchio's joint Jacobians of one
configuration: for a point x carried by joint j, the column of every joint k that moves j
is v_k + w_k x x, with (v_k, w_k) joint k's spatial velocity column in world axes at the
world origin (Pinocchio's WORLD convention), and zero elsewhere. With mimic joints
Pinocchio gives one column per joint, mimic ones included; those are mapped onto the
columns of q with :attr:`RobotModel.velocity_map` (a mimic column adds ``multiplier``
times to its leader's), as in SafetyState.
"""

from __future__ import annotations

import numpy as np
import pinocchio as pin

from modelctl.model import RobotModel


class PointJacobians:
    """Joint Jacobians of one configuration, then (3, nv) Jacobians of points on the bodies.

    Built once per model; :meth:`update` and :meth:`point` write into buffers made here.
    """

    def __init__(self, model: RobotModel) -> None:
        self.model = model
        self.data = model.pin.createData()
        self._q = pin.neutral(model.pin)
        ext = int(getattr(model.pin, "nvExtended", model.pin.nv))
        self._map = model.velocity_map
        #: per joint: 1 in the (extended) columns of the joints that move it
        self._moves = np.zeros((model.pin.njoints, ext))
        for j in range(1, model.pin.njoints):
            for k in model.pin.supports[j]:
                if k > 0:
                    jm = model.pin.joints[k]
                    start = int(getattr(jm, "idx_vExtended", jm.idx_v))
                    width = int(getattr(jm, "nvExtended", jm.nv))
                    self._moves[j, start:start + width] = 1.0
        self._J = np.zeros((6, ext))
        self._col = np.zeros((3, ext))

    def update(self, q: np.ndarray) -> None:
        """The joint Jacobians at configuration ``q`` (model order, rad or m)."""
        self._J[:] = pin.computeJointJacobians(self.model.pin, self.data,
                                               self.model.to_pinocchio(q, self._q))

    def point(self, joint: int, x: np.ndarray, out: np.ndarray) -> np.ndarray:
        """d x / d q (3, nv) of the world point ``x`` fixed to ``joint``'s body, into ``out``."""
        v, w, c = self._J[:3], self._J[3:], self._col
        # v + w x x, column by column
        c[0] = v[0] + w[1] * x[2] - w[2] * x[1]
        c[1] = v[1] + w[2] * x[0] - w[0] * x[2]
        c[2] = v[2] + w[0] * x[1] - w[1] * x[0]
        c *= self._moves[joint]
        if self._map is None:
            out[:] = c
        else:
            np.matmul(c, self._map, out=out)
        return out
