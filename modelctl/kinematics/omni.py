"""Closed-form kinematics of the Phantom Omni armature (thesis §3), corrected where misprinted.

``theta`` = (theta1 waist, theta2 shoulder, theta3 *absolute* lower-arm angle), as in
Jarillo-Silva et al. and eq. 3.1; positions are in metres in the OpenHaptics device frame
(x right, y up, z toward the user; origin out in the workspace). The device API reports
millimetres: convert at the edge with :data:`MM`. All functions broadcast over leading
dimensions. The URDF's elbow joint is relative (theta3 - theta2): see :func:`to_model_q`.
Errata: ``docs/thesis-errata.md``.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from modelctl.errors import InputError, SingularConfiguration, Unreachable

#: metres per millimetre (the Omni's API unit)
MM = 1e-3


@dataclass(frozen=True)
class OmniGeometry:
    """Link lengths of §3.2 (m): L1 = L2 = 135.0, L3 = 25.0, L4 = 170.0 mm."""

    L1: float = 0.135
    L2: float = 0.135
    L3: float = 0.025
    L4: float = 0.170


THESIS = OmniGeometry()


def _theta(theta: object) -> np.ndarray:
    arr = np.asarray(theta, dtype=float)
    if arr.shape[-1:] != (3,):
        raise InputError(f"expected 3 Omni joint angles per configuration, got shape {arr.shape}")
    return arr


def fk(theta: object, g: OmniGeometry = THESIS) -> np.ndarray:
    """Gimbal-centre position P (..., 3) in metres (eq. 3.1)."""
    t = _theta(theta)
    c1, s1 = np.cos(t[..., 0]), np.sin(t[..., 0])
    rho = g.L1 * np.cos(t[..., 1]) + g.L2 * np.sin(t[..., 2])
    return np.stack([-s1 * rho,
                     g.L1 * np.sin(t[..., 1]) - g.L2 * np.cos(t[..., 2]) + g.L3,
                     c1 * rho - g.L4], axis=-1)


def jacobian(theta: object, g: OmniGeometry = THESIS) -> np.ndarray:
    """dP/dtheta (..., 3, 3) in m/rad (eq. 3.13)."""
    t = _theta(theta)
    c1, s1 = np.cos(t[..., 0]), np.sin(t[..., 0])
    c2, s2 = np.cos(t[..., 1]), np.sin(t[..., 1])
    c3, s3 = np.cos(t[..., 2]), np.sin(t[..., 2])
    rho = g.L1 * c2 + g.L2 * s3
    J = np.zeros((*t.shape[:-1], 3, 3))
    J[..., 0, 0], J[..., 0, 1], J[..., 0, 2] = -c1 * rho, g.L1 * s1 * s2, -g.L2 * s1 * c3
    J[..., 1, 1], J[..., 1, 2] = g.L1 * c2, g.L2 * s3
    J[..., 2, 0], J[..., 2, 1], J[..., 2, 2] = -s1 * rho, -g.L1 * c1 * s2, g.L2 * c1 * c3
    return J


def fk_scalar(t1: float, t2: float, t3: float, g: OmniGeometry = THESIS
              ) -> tuple[float, float, float]:
    """:func:`fk` of one configuration in plain floats (eq. 3.1): a servo tick at 1 kHz
    pays no array overhead."""
    s1, c1 = math.sin(t1), math.cos(t1)
    rho = g.L1 * math.cos(t2) + g.L2 * math.sin(t3)
    return -s1 * rho, g.L1 * math.sin(t2) - g.L2 * math.cos(t3) + g.L3, c1 * rho - g.L4


def jacobian_scalar(t1: float, t2: float, t3: float, out: np.ndarray,
                    g: OmniGeometry = THESIS) -> np.ndarray:
    """:func:`jacobian` of one configuration into ``out`` (3, 3), computed in floats."""
    c1, s1 = math.cos(t1), math.sin(t1)
    c2, s2 = math.cos(t2), math.sin(t2)
    c3, s3 = math.cos(t3), math.sin(t3)
    rho = g.L1 * c2 + g.L2 * s3
    out[0, 0], out[0, 1], out[0, 2] = -c1 * rho, g.L1 * s1 * s2, -g.L2 * s1 * c3
    out[1, 0], out[1, 1], out[1, 2] = 0.0, g.L1 * c2, g.L2 * s3
    out[2, 0], out[2, 1], out[2, 2] = -s1 * rho, -g.L1 * c1 * s2, g.L2 * c1 * c3
    return out


def singularity_measures(theta: object, g: OmniGeometry = THESIS
                         ) -> tuple[np.ndarray, np.ndarray]:
    """The two factors of det J (eq. 3.15), each scaled to 1 at its best.

    ``rho / (L1 + L2)``: distance of the gimbal centre from the waist axis;
    ``cos(theta2 - theta3)``: 0 when the arm is fully stretched or folded.
    det J = -rho L1 L2 cos(theta2 - theta3).
    """
    t = _theta(theta)
    rho = g.L1 * np.cos(t[..., 1]) + g.L2 * np.sin(t[..., 2])
    return rho / (g.L1 + g.L2), np.cos(t[..., 1] - t[..., 2])


def jacobian_inverse(theta: object, g: OmniGeometry = THESIS, tol: float = 1e-9) -> np.ndarray:
    """J^-1 (..., 3, 3) in closed form (eq. 3.16, corrected).

    det J = -rho L1 L2 cos(theta2 - theta3).

    Raises :class:`SingularConfiguration` where the gimbal centre is on the waist axis
    (rho = L1 c2 + L2 s3 = 0) or the arm is fully stretched or folded
    (cos(theta2 - theta3) = 0), each judged relative to ``tol``.
    """
    t = _theta(theta)
    c1, s1 = np.cos(t[..., 0]), np.sin(t[..., 0])
    c2, s2 = np.cos(t[..., 1]), np.sin(t[..., 1])
    c3, s3 = np.cos(t[..., 2]), np.sin(t[..., 2])
    rho = g.L1 * c2 + g.L2 * s3
    c23 = np.cos(t[..., 1] - t[..., 2])
    near_axis, stretch = singularity_measures(t, g)
    if np.any(np.abs(near_axis) < tol) or np.any(np.abs(stretch) < tol):
        raise SingularConfiguration(
            "the Omni is at a singular configuration (gimbal centre on the waist axis, or arm "
            "fully stretched or folded): J has no inverse (eq. 3.15)")
    G = np.zeros((*t.shape[:-1], 3, 3))
    G[..., 0, 0], G[..., 0, 2] = -c1 / rho, -s1 / rho
    k2 = 1.0 / (g.L1 * c23)
    G[..., 1, 0], G[..., 1, 1], G[..., 1, 2] = s1 * s3 * k2, c3 * k2, -c1 * s3 * k2
    k3 = 1.0 / (g.L2 * c23)
    G[..., 2, 0], G[..., 2, 1], G[..., 2, 2] = -s1 * c2 * k3, s2 * k3, c1 * c2 * k3
    return G


def ik_batch(p: object, g: OmniGeometry = THESIS) -> tuple[np.ndarray, np.ndarray]:
    """Vectorised inverse kinematics (eq. 3.2-3.11, corrected): ``(theta, reachable)``."""
    p = np.asarray(p, dtype=float)
    x, y, z = p[..., 0], p[..., 1], p[..., 2]
    t1 = -np.arctan2(x, z + g.L4)                                   # (3.2)
    R = np.hypot(x, z + g.L4)                                       # (3.3)
    Y = y - g.L3
    beta = np.arctan2(Y, R)                                         # (3.4)
    r = np.hypot(R, Y)                                              # (3.5)
    with np.errstate(divide="ignore", invalid="ignore"):
        D1 = (g.L1**2 + r**2 - g.L2**2) / (2 * g.L1 * r)            # (3.6)
    D2 = (g.L1**2 + g.L2**2 - r**2) / (2 * g.L1 * g.L2)             # (3.9)
    reachable = (r > 1e-12) & (np.abs(D1) <= 1 + 1e-12) & (np.abs(D2) <= 1 + 1e-12)
    D1 = np.clip(np.nan_to_num(D1), -1.0, 1.0)
    D2 = np.clip(D2, -1.0, 1.0)
    gamma = np.arctan2(np.sqrt((1 - D1) * (1 + D1)), D1)            # (3.7)
    t2 = beta + gamma                                               # (3.8)
    alpha = np.arctan2(np.sqrt((1 - D2) * (1 + D2)), D2)            # (3.10)
    t3 = t2 + alpha - np.pi / 2                                     # (3.11) corrected: -pi/2
    theta = np.stack([t1, t2, t3], axis=-1)
    theta[~reachable] = np.nan
    return theta, reachable


def ik(p: object, g: OmniGeometry = THESIS) -> np.ndarray:
    """Joint angles (3,) of the armature for the gimbal-centre position ``p`` (m)."""
    arr = np.asarray(p, dtype=float)
    if arr.shape != (3,) or not np.all(np.isfinite(arr)):
        raise InputError(f"position must be 3 finite numbers (x, y, z in m), got {arr.tolist()}")
    theta, ok = ik_batch(arr, g)
    if not ok:
        raise Unreachable(f"Omni position ({arr[0]:.4f}, {arr[1]:.4f}, {arr[2]:.4f}) m is out of "
                          f"the armature's reach ({abs(g.L1 - g.L2):.3f} < r < {g.L1 + g.L2:.3f} m "
                          "from the shoulder)")
    return theta


def to_model_q(theta: object) -> np.ndarray:
    """Thesis angles (theta1, theta2, theta3 absolute) -> URDF joints (waist, shoulder, elbow).

    The URDF elbow is relative: elbow = theta3 - theta2.
    """
    t = _theta(theta)
    return np.stack([t[..., 0], t[..., 1], t[..., 2] - t[..., 1]], axis=-1)


def from_model_q(q: object) -> np.ndarray:
    """URDF joints (waist, shoulder, elbow relative) -> thesis angles (theta3 absolute)."""
    t = _theta(q)
    return np.stack([t[..., 0], t[..., 1], t[..., 2] + t[..., 1]], axis=-1)
