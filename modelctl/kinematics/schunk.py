"""Closed-form kinematics of the Schunk 5-DOF arm (thesis §4), corrected where misprinted.

All functions take SI units (m, rad) and broadcast over leading dimensions: ``q`` may be
(5,) or (N, 5). Joint angles follow Table 4.1 (standard DH): positive theta2..theta4 pitch
the arm *down*, so z = d1 - a2 s2 - a3 s23 - a4 s234. The approach angle theta_d =
theta2 + theta3 + theta4 (eq. 4.16) is the pitch of link a4 below the horizontal.

Two wrist conventions exist (see ``urdf/schunk_5dof.urdf``): ``wrist="dh"`` is the thesis's
T_0^5 = A1 A2 A3 A4 A5 with theta5 about z4 (perpendicular to a4); ``wrist="roll"`` is the
physical PRL-60, A1 A2 A3 A4 Rx(q5), a roll about the approach axis x4, which is what the
URDF models. Positions are the same for both. Errata: ``docs/thesis-errata.md``.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Literal

import numpy as np

from modelctl.errors import InputError, SingularConfiguration, Unreachable

Wrist = Literal["dh", "roll"]
Elbow = Literal["up", "down"]
Reach = Literal["front", "back"]


@dataclass(frozen=True)
class SchunkDH:
    """DH parameters of Table 4.1 (m) and the wire-cutter length of §4.6 (m)."""

    d1: float = 0.268
    a2: float = 0.190
    a3: float = 0.170
    a4: float = 0.3623
    cutter: float = 0.082

    def table(self) -> tuple[tuple[float, float, float], ...]:
        """Rows (a_i, alpha_i, d_i) of Table 4.1 for i = 1..5."""
        h = np.pi / 2
        return ((0.0, -h, self.d1), (self.a2, 0.0, 0.0), (self.a3, 0.0, 0.0),
                (self.a4, h, 0.0), (0.0, 0.0, 0.0))


#: The thesis's arm: d1 = 268.0, a2 = 190.0, a3 = 170.0, a4 = 362.3 mm; cutter 82 mm.
THESIS = SchunkDH()


def _q(q: object, n: int = 5) -> np.ndarray:
    arr = np.asarray(q, dtype=float)
    if arr.shape[-1:] != (n,):
        raise InputError(f"expected {n} joint values per configuration, got shape {arr.shape}")
    return arr


def dh(theta: np.ndarray, d: float, a: float, alpha: float) -> np.ndarray:
    """One standard DH transform A = Rz(theta) Tz(d) Tx(a) Rx(alpha) (the form of 4.1-4.5)."""
    theta = np.asarray(theta, dtype=float)
    c, s = np.cos(theta), np.sin(theta)
    ca, sa = np.cos(alpha), np.sin(alpha)
    out = np.zeros((*theta.shape, 4, 4))
    out[..., 0, 0], out[..., 0, 1], out[..., 0, 2], out[..., 0, 3] = c, -s * ca, s * sa, a * c
    out[..., 1, 0], out[..., 1, 1], out[..., 1, 2], out[..., 1, 3] = s, c * ca, -c * sa, a * s
    out[..., 2, 1], out[..., 2, 2], out[..., 2, 3] = sa, ca, d
    out[..., 3, 3] = 1.0
    return out


def dh_chain(q: object, params: SchunkDH = THESIS) -> np.ndarray:
    """T_0^5 as the literal matrix product A1 A2 A3 A4 A5 of Table 4.1 (no closed form).

    This is the independent reference the closed form :func:`fk` is checked against.
    """
    q = _q(q)
    out = np.broadcast_to(np.eye(4), (*q.shape[:-1], 4, 4)).copy()
    for i, (a, alpha, d) in enumerate(params.table()):
        out = out @ dh(q[..., i], d, a, alpha)
    return out


def fk(q: object, params: SchunkDH = THESIS, wrist: Wrist = "dh") -> np.ndarray:
    """Base-to-tcp transform (..., 4, 4), closed form of eq. 4.6 (corrected, see errata).

    ``wrist="dh"``: T_0^5 of the thesis (theta5 about z4). ``wrist="roll"``:
    A1 A2 A3 A4 Rx(q5), the physical roll about the approach axis, as in the URDF.
    """
    q = _q(q)
    c1, s1 = np.cos(q[..., 0]), np.sin(q[..., 0])
    q23 = q[..., 1] + q[..., 2]
    q234 = q23 + q[..., 3]
    c234, s234 = np.cos(q234), np.sin(q234)
    c5, s5 = np.cos(q[..., 4]), np.sin(q[..., 4])
    reach = params.a2 * np.cos(q[..., 1]) + params.a3 * np.cos(q23) + params.a4 * c234
    drop = params.a2 * np.sin(q[..., 1]) + params.a3 * np.sin(q23) + params.a4 * s234
    # columns of R04 = A1..A4 rotation: x4 along link a4, y4, z4 (the DH joint-5 axis)
    x4 = np.stack([c1 * c234, s1 * c234, -s234], axis=-1)
    y4 = np.stack([-s1, c1, np.zeros_like(c1)], axis=-1)
    z4 = np.stack([c1 * s234, s1 * s234, c234], axis=-1)
    c5, s5 = c5[..., None], s5[..., None]
    out = np.zeros((*q.shape[:-1], 4, 4))
    if wrist == "dh":  # R04 Rz(q5)
        out[..., :3, 0] = c5 * x4 + s5 * y4
        out[..., :3, 1] = -s5 * x4 + c5 * y4
        out[..., :3, 2] = z4
    elif wrist == "roll":  # R04 Rx(q5)
        out[..., :3, 0] = x4
        out[..., :3, 1] = c5 * y4 + s5 * z4
        out[..., :3, 2] = -s5 * y4 + c5 * z4
    else:
        raise InputError(f"wrist must be 'dh' or 'roll', not {wrist!r}")
    out[..., 0, 3] = c1 * reach
    out[..., 1, 3] = s1 * reach
    out[..., 2, 3] = params.d1 - drop
    out[..., 3, 3] = 1.0
    return out


def position(q: object, params: SchunkDH = THESIS) -> np.ndarray:
    """Tcp position (..., 3): the last column of eq. 4.6."""
    return fk(q, params)[..., :3, 3]


def approach_vector(q: object) -> np.ndarray:
    """Unit approach direction (..., 3): x4, along link a4 toward the finger tips."""
    q = _q(q)
    q234 = q[..., 1] + q[..., 2] + q[..., 3]
    c1, s1 = np.cos(q[..., 0]), np.sin(q[..., 0])
    return np.stack([c1 * np.cos(q234), s1 * np.cos(q234), -np.sin(q234)], axis=-1)


def cutter_tip(q: object, params: SchunkDH = THESIS) -> np.ndarray:
    """Cutter-tip position (..., 3): ``params.cutter`` beyond the tcp along the approach."""
    return position(q, params) + params.cutter * approach_vector(q)


def jacobian(q: object, params: SchunkDH = THESIS) -> np.ndarray:
    """Position Jacobian (..., 3, 4) of the tcp with respect to theta1..theta4 (eq. 4.19).

    Joint 5 does not move the tcp in either wrist convention, so it has no column.
    """
    q = _q(q)
    c1, s1 = np.cos(q[..., 0]), np.sin(q[..., 0])
    q2, q23 = q[..., 1], q[..., 1] + q[..., 2]
    q234 = q23 + q[..., 3]
    a2, a3, a4 = params.a2, params.a3, params.a4
    reach = a2 * np.cos(q2) + a3 * np.cos(q23) + a4 * np.cos(q234)
    drop2 = a2 * np.sin(q2) + a3 * np.sin(q23) + a4 * np.sin(q234)
    drop3 = a3 * np.sin(q23) + a4 * np.sin(q234)
    reach3 = a3 * np.cos(q23) + a4 * np.cos(q234)
    drop4 = a4 * np.sin(q234)
    reach4 = a4 * np.cos(q234)
    J = np.zeros((*q.shape[:-1], 3, 4))
    J[..., 0, 0], J[..., 1, 0] = -s1 * reach, c1 * reach            # J11, J21 (J31 = 0)
    J[..., 0, 1], J[..., 1, 1], J[..., 2, 1] = -c1 * drop2, -s1 * drop2, -reach
    J[..., 0, 2], J[..., 1, 2], J[..., 2, 2] = -c1 * drop3, -s1 * drop3, -reach3
    J[..., 0, 3], J[..., 1, 3], J[..., 2, 3] = -c1 * drop4, -s1 * drop4, -reach4
    return J


def pinv(J: object, tol: float = 1e-12) -> np.ndarray:
    """Moore-Penrose pseudo-inverse J^T (J J^T)^-1 of a (3, 4) Jacobian (eq. 4.20).

    Raises :class:`SingularConfiguration` where J J^T is singular (rank < 3), judged by
    its reciprocal condition number falling below ``tol``.
    """
    J = np.asarray(J, dtype=float)
    if J.shape != (3, 4):
        raise InputError(f"pinv expects a (3, 4) Jacobian, got shape {J.shape}")
    if not np.all(np.isfinite(J)):
        raise InputError("pinv: the Jacobian has non-finite entries")
    JJt = J @ J.T
    eig = np.linalg.eigvalsh(JJt)
    if eig[-1] <= 0.0 or eig[0] / eig[-1] < tol:
        raise SingularConfiguration(
            "the arm is at a singular configuration (J J^T is not invertible, eq. 4.20); "
            "move away from the stretched or folded arm or the base axis")
    return J.T @ np.linalg.inv(JJt)


def wrap(angle: np.ndarray) -> np.ndarray:
    """Angles wrapped to [-pi, pi)."""
    return (np.asarray(angle) + np.pi) % (2 * np.pi) - np.pi


def ik_batch(p: np.ndarray, approach: np.ndarray, elbow: Elbow = "up", reach: Reach = "front",
             params: SchunkDH = THESIS) -> tuple[np.ndarray, np.ndarray]:
    """Vectorised inverse kinematics (eq. 4.7-4.16, corrected): ``(q (..., 5), reachable)``.

    Unreachable targets give NaN rows and ``reachable = False``; q5 is 0.
    """
    p = np.asarray(p, dtype=float)
    approach = np.asarray(approach, dtype=float)
    x, y, z = p[..., 0], p[..., 1], p[..., 2]
    if reach == "front":
        t1, r1 = np.arctan2(y, x), np.hypot(x, y)                     # (4.7), (4.8)
    elif reach == "back":
        t1, r1 = np.arctan2(-y, -x), -np.hypot(x, y)
    else:
        raise InputError(f"reach must be 'front' or 'back', not {reach!r}")
    if elbow not in ("up", "down"):
        raise InputError(f"elbow must be 'up' or 'down', not {elbow!r}")
    s1 = params.d1 - z                                   # (4.8) corrected: s1 = d1 - z
    r2 = r1 - params.a4 * np.cos(approach)               # (4.9)
    s2 = s1 - params.a4 * np.sin(approach)
    a2, a3 = params.a2, params.a3
    c3 = (r2 * r2 + s2 * s2 - a2 * a2 - a3 * a3) / (2 * a2 * a3)   # = -D of (4.10)
    reachable = np.abs(c3) <= 1.0 + 1e-12
    c3 = np.clip(c3, -1.0, 1.0)
    s3 = np.sqrt((1.0 - c3) * (1.0 + c3))                # sin(beta), (4.11)
    if elbow == "down":
        s3 = -s3
    t3 = np.arctan2(s3, c3)                              # (4.13): +(pi - beta) is elbow up
    alpha = np.arctan2(a3 * s3, a2 + a3 * c3)            # (4.14)
    t2 = np.arctan2(s2, r2) - alpha                      # (4.15)
    t4 = approach - (t2 + t3)                            # (4.16)
    q = np.stack([t1, wrap(t2), t3, wrap(t4), np.zeros_like(t1)], axis=-1)
    q[~reachable] = np.nan
    return q, reachable


def ik(position: object, approach: float, elbow: Elbow = "up", reach: Reach = "front",
       q5: float = 0.0, params: SchunkDH = THESIS) -> np.ndarray:
    """Joint angles (5,) that put the tcp at ``position`` with approach angle ``approach``.

    ``approach`` is theta_d = theta2 + theta3 + theta4 (rad, positive = pointing down).
    ``elbow="up"`` is the solution theta3 > 0, whose elbow lies above the line from the
    shoulder to the wrist when reaching in front; ``reach="back"`` reaches over the base
    (theta1 = atan2(y, x) + pi). Raises :class:`Unreachable` outside the workspace.
    """
    p = np.asarray(position, dtype=float)
    if p.shape != (3,) or not np.all(np.isfinite(p)):
        raise InputError(f"position must be 3 finite numbers (x, y, z in m), got {p.tolist()}")
    if not np.isfinite(approach) or not np.isfinite(q5):
        raise InputError("approach and q5 must be finite angles in rad")
    q, ok = ik_batch(p, np.float64(approach), elbow, reach, params)
    if not ok:
        raise Unreachable(
            f"position ({p[0]:.4f}, {p[1]:.4f}, {p[2]:.4f}) m with approach {approach:.4f} rad "
            "is out of reach of the arm; move the target closer or change the approach angle")
    q[4] = q5
    return q
