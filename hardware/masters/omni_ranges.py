"""Joint ranges and the home (inkwell) pose of the Phantom Omni (device-facts §4.3, §6.4).

The ranges are those of the Touch convention ([SAW] README, degrees converted to rad): waist
θ1 ±0.960, shoulder θ2 0 … 1.745, *relative* elbow θ3 − θ2 −0.785 … 1.222 (the mechanical
stop acts on the angle between the two links, so the absolute θ3 of thesis §3 follows θ2),
gimbal yaw θ4 ±2.531, pitch θ5 −1.396 … 0.960, roll θ6 ±2.618 rad. The home pose is the
inkwell, θ = (0, 0.2618, −0.3665 absolute, 0, 0.7854, 0) rad, whose stylus point P is about
(0, −66, −88) mm by the FK of eq. 3.1.

Angles are the "raw" convention of :class:`modelctl.seams.MasterState` for the Omni:
θ1 … θ6 with θ3 the absolute lower-arm angle. Pure numpy; depends on nothing of modelctl
but the closed-form kinematics of ``modelctl.kinematics.omni``.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from modelctl.kinematics.omni import THESIS, OmniGeometry, ik_batch

#: the inkwell pose (raw convention, θ3 absolute), rad
HOME = (0.0, 0.2618, -0.3665, 0.0, 0.7854, 0.0)


@dataclass(frozen=True)
class OmniRanges:
    """Closed joint ranges, rad. ``elbow`` bounds the relative elbow θ3 − θ2."""

    waist: tuple[float, float] = (-0.960, 0.960)
    shoulder: tuple[float, float] = (0.0, 1.745)
    elbow: tuple[float, float] = (-0.785, 1.222)
    yaw: tuple[float, float] = (-2.531, 2.531)
    pitch: tuple[float, float] = (-1.396, 0.960)
    roll: tuple[float, float] = (-2.618, 2.618)

    def bounds(self) -> tuple[np.ndarray, np.ndarray]:
        """(lower, upper) of (θ1, θ2, θ3 − θ2, θ4, θ5, θ6), each shape (6,)."""
        rows = (self.waist, self.shoulder, self.elbow, self.yaw, self.pitch, self.roll)
        return (np.array([r[0] for r in rows]), np.array([r[1] for r in rows]))

    def clamp(self, theta: np.ndarray, out: np.ndarray | None = None) -> tuple[np.ndarray, bool]:
        """Clamp six raw angles (θ3 absolute) into the ranges: ``(clamped, was_clamped)``.

        θ2 is clamped first, then the relative elbow θ3 − θ2 against the clamped θ2: the
        absolute θ3 keeps its value unless the relative elbow leaves its range. The result
        always satisfies :meth:`contains`.
        """
        t = np.asarray(theta, dtype=float)
        if t.shape != (6,):
            raise ValueError(f"expected 6 Omni joint angles, got shape {t.shape}")
        res = np.empty(6) if out is None else out
        res[:] = t
        rows = (self.waist, self.shoulder, None, self.yaw, self.pitch, self.roll)
        for i, r in enumerate(rows):
            if r is not None:
                res[i] = min(max(res[i], r[0]), r[1])
        rel = min(max(t[2] - res[1], self.elbow[0]), self.elbow[1])
        res[2] = res[1] + rel
        # exact comparison: unclamped values are copied bit for bit, θ3 = θ2 + (θ3 − θ2)
        # may differ by one rounding, which is not a clamp
        changed = bool(np.any(np.abs(res - t) > 1e-12))
        return res, changed

    def contains(self, theta: object, tol: float = 1e-12) -> np.ndarray | bool:
        """Whether raw angles (..., 6) or armature angles (..., 3) lie in the ranges."""
        t = np.asarray(theta, dtype=float)
        n = t.shape[-1]
        if n not in (3, 6):
            raise ValueError(f"expected 3 or 6 Omni joint angles, got shape {t.shape}")
        lo, hi = self.bounds()
        v = t.copy()
        v[..., 2] = t[..., 2] - t[..., 1]
        ok = np.all((v >= lo[:n] - tol) & (v <= hi[:n] + tol), axis=-1)
        return bool(ok) if ok.ndim == 0 else ok

    def reachable(self, p: object, g: OmniGeometry = THESIS) -> np.ndarray | bool:
        """The workspace check: whether stylus points ``p`` (..., 3), m, device frame, can be
        reached by the armature (eq. 3.2–3.11) with θ1 … θ3 inside the ranges."""
        theta, ok = ik_batch(np.asarray(p, dtype=float), g)
        inside = np.where(ok, self.contains(np.nan_to_num(theta)), False)
        return bool(inside) if inside.ndim == 0 else inside


#: the ranges of device-facts §6.4
TOUCH_RANGES = OmniRanges()
