"""Position-position command, PPC (thesis §6.1, eq. 6.2-6.3), with clutching.

Eq. 6.2 maps the Omni's angles straight onto the arm's joints, q = K u, with u of eq. 6.3
(:mod:`strategies.omni_input`) and K = diag(k1, k2, 0, k4, k5). This strategy uses the
same map on displacements, measured from where the operator engaged (pressed the deadman):

    q_cmd = q_engage + K (u - u_engage)

with q_engage the configuration the guard last let through (``SlaveState.q_sent``) and
u_engage the master's u at that moment. It is eq. 6.2 with an offset, q = K u + c,
c = q_engage - K u_engage, re-captured at every engage (clutching): the arm does not jump
when the operator engages wherever the stylus happens to be, and the operator can release
the deadman, re-centre the stylus and engage again to cover more than the Omni's range.
Eq. 6.2 itself is the special case c = 0, i.e. engaging at the pose where q_engage = K u.
A zero gain holds its joint where it was at engage (the thesis's joint 3: 0 when the arm
starts with q3 = 0). Every command is clamped to the joint limits of ``SlaveState``
(lower, upper); the guard judges it anyway.

Gains (the thesis gives none; ``docs/strategies.md`` has the derivation). With joint 3 at
0 the arm is a two-link arm (a2 + a3 = 0.360 m, then 0.444 m from joint 4 to the cutter
tip) like the Omni's armature (135/135 mm). The three wire stations (0.35-0.6 m from the
base, ±60°, cutter tip 2-15 cm above the table) need, with q3 = 0 and the cutter pointing
down (elbow up): q1 ∈ [-1.05, 1.05], q2 ∈ [-0.98, -0.32], q4 ∈ [1.27, 2.21]. Joint 4's
1.96 soft limit cuts off the near part: with q3 = 0 the tip reaches 2 cm above the table
from R = 0.38 m out and 15 cm from 0.44 m; closer stations need joint 3 bent at engage
(k3 = 0 holds it; q3 = 0.4 reaches 0.35 m at 8 cm).

- k2 = k4 = -1: the arm takes the posture of the Omni's armature (its upper arm and
  forearm at the elevations of the Omni's upper and lower arm; the signs flip because the
  arm's pitch joints are positive downward). Stylus down → cutter down at every pose of
  the Omni's range (tested), and the spans the task needs (0.66 and 0.69 rad) are 38 %
  and 34 % of the shoulder's 1.745 rad and the relative elbow's 2.0 rad: no clutch.
  Even without clutching (eq. 6.2), the posture copy lands the task inside the Omni's
  range (θm2 ∈ [0.32, 0.98], θm3 - θm2 ∈ [-0.39, 0.30]).
- k1 = 1.5: the stations at ±60° need ±0.70 rad of the waist's ±0.96 (73 %), no clutch;
  the whole waist covers ±1.44 rad; stylus left (θm1 > 0) → cutter left (q1 > 0, seen by
  an operator behind the arm facing +x). With k1 = 1 the outer stations (±1.05 rad) lie
  just beyond the waist's ±0.96 and need one clutch.
- k5 = -1: the stylus's yaw about the Omni's lower arm turns the cutter about its own axis
  in the same sense seen from above (positive yaw = stylus to the right, device-facts
  §4.3; arm joint 5's axis points down along the cutter at the stations).

Forward/back is a mirror: the Omni's arm reaches toward the operator, the Schunk away, so
pulling the stylus toward you stretches the arm away from you. No sign choice of a joint
map changes that without turning up into down.
"""

from __future__ import annotations

from collections.abc import Mapping
from typing import Any

import numpy as np

from modelctl.model import RobotModel
from modelctl.seams import MasterState, SlaveState
from strategies import params as sp
from strategies.omni_input import SIZE, omni_u

#: default K = diag(k1 .. k5) (see the module docstring)
DEFAULT_GAINS: tuple[float, ...] = (1.5, -1.0, 0.0, -1.0, -1.0)
#: number of Omni joints eq. 6.3 reads (θ1 .. θ4)
MASTER_JOINTS = 4


class PositionPosition:
    """PPC with clutching: ``q = q_engage + K (u - u_engage)`` (eq. 6.2-6.3), clamped."""

    name = "ppc"

    def __init__(self, model: RobotModel, gains: np.ndarray) -> None:
        self.gains = np.array(gains, dtype=float)
        if self.gains.shape != (SIZE,) or model.nv != SIZE:
            raise ValueError(f"PPC maps onto a {SIZE}-joint arm, got {model.nv} joints")
        self._lower, self._upper = sp.limits(model)
        self._u = np.zeros(SIZE)
        self._u0 = np.zeros(SIZE)
        self._q0 = np.zeros(SIZE)
        self._out = np.zeros(SIZE)
        self.engaged = False

    # -- helpers shared with the strategies built on PPC -------------------------------
    def _bounds(self, slave: SlaveState) -> tuple[np.ndarray, np.ndarray]:
        if slave.lower.shape == self._lower.shape and slave.upper.shape == self._upper.shape:
            return slave.lower, slave.upper
        return self._lower, self._upper

    def recapture(self, master: MasterState, q: np.ndarray) -> None:
        """Take ``q`` as the command at the master's present u (the clutch offset)."""
        omni_u(master.joints, self._u0)
        np.copyto(self._q0, q)

    def position(self, master: MasterState, out: np.ndarray) -> np.ndarray:
        """``out = q_engage + K (u - u_engage)`` (unclamped)."""
        omni_u(master.joints, self._u)
        np.subtract(self._u, self._u0, out=self._u)
        np.multiply(self.gains, self._u, out=self._u)
        np.add(self._q0, self._u, out=out)
        return out

    # -- the Strategy seam -------------------------------------------------------------
    def engage(self, master: MasterState, slave: SlaveState) -> None:
        """Capture the clutch offset; a non-finite reading is refused (InputError)."""
        sp.check_engage(master, slave, MASTER_JOINTS, self.name)
        self.recapture(master, slave.q_sent)
        np.copyto(self._out, slave.q_sent)      # the last command, until the first cycle
        self.engaged = True

    def master_jacobian(self, master: MasterState, slave: SlaveState, out: np.ndarray
                        ) -> bool:
        """∂q/∂θ (nv × master joints) for force feedback: K ∂u/∂θ of eq. 6.2–6.3 (the
        command before its clamp to the joint range: the operator's intent)."""
        if out.shape[0] != SIZE or out.shape[1] < MASTER_JOINTS:
            return False
        out[:] = 0.0
        k = self.gains
        out[0, 0] = k[0]                   # u1 = θm1
        out[1, 1] = k[1]                   # u2 = θm2
        out[3, 2], out[3, 1] = k[3], -k[3]  # u4 = θm3 − θm2 − π/2
        out[4, 3] = k[4]                   # u5 = θm4
        return True

    def command(self, master: MasterState, slave: SlaveState, dt: float) -> np.ndarray:
        """The clamped joint command (the same array every call). Before the first
        :meth:`engage` it holds ``slave.q_sent``."""
        if not self.engaged:
            np.copyto(self._out, slave.q_sent)
            return self._out
        self.position(master, self._out)
        lower, upper = self._bounds(slave)
        np.clip(self._out, lower, upper, out=self._out)
        return self._out


def create(model: RobotModel, params: Mapping[str, Any], where: str) -> PositionPosition:
    """Position-position (eq. 6.2-6.3): the arm copies the Omni's armature posture, clutched."""
    t = sp.table("ppc", params, where)
    k = sp.gains(t, model, DEFAULT_GAINS)
    t.done()
    return PositionPosition(model, k)
