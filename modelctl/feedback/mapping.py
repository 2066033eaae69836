"""How the operator's hand reaches the arm, both ways: the strategy's map from the master's
joints to the arm's command, and the Omni's map from its armature to the stylus tip.

A force can act on the Omni's stylus tip P only (x, y, z: the gimbal carries no motors),
and P depends on the armature angles θ1 … θ3 alone (eq. 3.1). So, per cycle:

- ``A`` (nv × n_master): ∂q/∂θ, the strategy's ``master_jacobian`` (PPC: K ∂u/∂θ of
  eq. 6.2–6.3; a rate axis: its speed's answer times a look-ahead), restricted here to the
  armature columns ``A_arm`` (nv × 3);
- ``J`` (3 × 3): ∂P/∂θ of the armature (eq. 3.13, ``modelctl.kinematics.omni.jacobian``).

Then a joint-space gradient g of the arm (how a margin grows with q) becomes the stylus
direction that grows it: a small stylus displacement δx moves the armature by J⁻¹ δx and the
arm by A_arm J⁻¹ δx, so the margin changes by gᵀ A_arm J⁻¹ δx, largest along
J⁻ᵀ A_armᵀ g (:meth:`StylusMap.direction`). A joint-space displacement Δq of the arm
becomes the stylus displacement J A_arm⁺ Δq (:meth:`StylusMap.displacement`; A_arm⁺ the
pseudo-inverse: the armature motion that explains Δq best). Near a singular armature
(eq. 3.15: det J = −ρ L1 L2 cos(θ2 − θ3), zero with the gimbal on the waist axis or the
arm stretched out or folded; here when either factor, scaled to 1 at its best, is below
``min_factor``) or where the strategy declines, no force is mapped.
"""

from __future__ import annotations

import math
from typing import Any

import numpy as np

from modelctl.kinematics.omni import THESIS, OmniGeometry, jacobian_scalar

#: below this, a factor of det J (eq. 3.15, scaled to 1 at its best) puts the armature too
#: near a singular pose to turn a direction into a force (at the inkwell both are ≈ 0.9)
MIN_FACTOR = 0.05


class StylusMap:
    """The two maps of one cycle (see the module docstring)."""

    def __init__(self, strategy: Any, nv: int, n_master: int = 6,
                 min_factor: float = MIN_FACTOR, geometry: OmniGeometry = THESIS) -> None:
        self._jacobian = getattr(strategy, "master_jacobian", None)
        self.A = np.zeros((nv, n_master))
        self.A_arm = self.A[:, :3]
        self.J = np.zeros((3, 3))
        self.J_inv_T = np.zeros((3, 3))
        self.A_pinv = np.zeros((3, nv))
        self._A_last = b""
        self.min_factor = min_factor
        self.geometry = geometry
        #: whether the last :meth:`update` gave usable maps, and why not
        self.ok = False
        self.why_not = "not updated yet"

    @property
    def declined(self) -> bool:
        """The strategy has no ``master_jacobian``: it declines force feedback."""
        return self._jacobian is None

    def update(self, master: Any, slave: Any) -> bool:
        """Both maps at this reading; False when no force can be mapped (:attr:`why_not`)."""
        if self._jacobian is None:
            self.ok, self.why_not = False, "the strategy declines force feedback"
            return False
        if not self._jacobian(master, slave, self.A):
            self.ok, self.why_not = False, "the strategy declines at this reading"
            return False
        g = self.geometry
        t1, t2, t3 = master.joints[:3].tolist()
        reach = (g.L1 * math.cos(t2) + g.L2 * math.sin(t3)) / (g.L1 + g.L2)
        fold = math.cos(t2 - t3)
        if not (abs(reach) >= self.min_factor and abs(fold) >= self.min_factor):
            self.ok = False
            self.why_not = (f"the Omni's armature is near singular (det J factors {reach:.3f}, "
                            f"{fold:.3f})")
            return False
        J = jacobian_scalar(t1, t2, t3, self.J, g)
        _inverse_transpose(J, self.J_inv_T)
        key = self.A_arm.tobytes()
        if key != self._A_last:                  # PPC: the same every cycle
            self.A_pinv[:] = np.linalg.pinv(self.A_arm)
            self._A_last = key
        self.ok, self.why_not = True, ""
        return True

    def direction(self, gradient: np.ndarray, out: np.ndarray) -> float:
        """``out`` = the unit stylus direction that grows a margin of joint-space gradient
        ``gradient`` fastest; returns the margin's rate along it (per metre of stylus
        motion; 0: no direction, ``out`` zero)."""
        tau = self.A_arm.T @ gradient
        np.dot(self.J_inv_T, tau, out=out)
        norm = float(np.linalg.norm(out))
        if not norm > 1e-12:
            out[:] = 0.0
            return 0.0
        out /= norm
        return norm

    def arm_motion(self, force: np.ndarray, out: np.ndarray) -> np.ndarray:
        """``out`` = the arm's joint motion (rad per m of stylus motion, scaled by the
        force's N) for the stylus moving along ``force``: A_arm J⁻¹ F."""
        np.dot(self.A_arm, self.J_inv_T.T @ force, out=out)
        return out

    def displacement(self, dq: np.ndarray, out: np.ndarray) -> np.ndarray:
        """``out`` = the stylus displacement (m) that stands for the arm's joint
        displacement ``dq``."""
        np.dot(self.J, self.A_pinv @ dq, out=out)
        return out


def _inverse_transpose(J: np.ndarray, out: np.ndarray) -> np.ndarray:
    """``out`` = J⁻ᵀ of a 3 × 3 matrix by its cofactors (J⁻ᵀ = cof(J) / det J)."""
    (a, b, c), (d, e, f), (g, h, i) = J.tolist()     # floats: cheaper than indexing
    ca, cb, cc = e * i - f * h, f * g - d * i, d * h - e * g
    r = 1.0 / (a * ca + b * cb + c * cc)
    out[:] = ((ca * r, cb * r, cc * r),
              ((c * h - b * i) * r, (a * i - c * g) * r, (b * g - a * h) * r),
              ((b * f - c * e) * r, (c * d - a * f) * r, (a * e - b * d) * r))
    return out
