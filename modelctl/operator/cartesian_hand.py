"""The operator's hand in Cartesian terms: where the stylus point is, how to move it there.

A person who has seen that the cutter follows where the stylus goes (not how its joints
turn) stops thinking in the Omni's joints: they move the stylus point straight toward where
the cutter should go, and keep the stylus pointing the same way (the approach of the
cutter follows the stylus's pitch under a Cartesian strategy). This module gives the
scripted operator both:

- :func:`fit_cartesian`: from the familiarisation probes (each armature joint stepped up
  and down, :mod:`modelctl.operator.scripted`), whether the cutter's displacements are
  those of the stylus point turned and scaled: Δtip ≈ A ΔP (least squares over the six
  probes) with A not a mirror (det A > 0) and the two directions it answers best answered
  alike (their singular values within :data:`ISOTROPY`), explaining the probes to within
  :data:`RESIDUAL`. The third direction is not asked for: where the probes start, the arm
  may stand at the edge of its workspace (the stretched start pose, q = 0), and no
  strategy can move the cutter further out. A joint-to-joint map is far from that: PPC's
  posture copy mirrors front and back (pulling the stylus toward you stretches the arm
  away) and moves the cutter 1.5× more per stylus metre across than along (measured over
  simulated participants: det A from −17 to −23, σ1/σ2 about 1.9); a speed law is never
  tested (only when every axis answered by position);
- :class:`CartesianHand`: the stylus point P of θ1, θ2, θ3 − θ2 (eq. 3.1), the armature
  joint velocity that moves P at a wanted velocity (the Omni's Jacobian, eq. 3.13, damped
  least squares), and the gimbal angles θ4, θ5 that keep the stylus axis pointing along a
  held direction (the chain of :mod:`modelctl.kinematics.stylus`, inverted). The person tilts the
  stylus as they want the cutter tilted: to point it into a station's face (along the
  face's inward normal, as far down as :data:`STEEPEST`), the stylus is turned from the
  attitude it had at the first engage, when the cutter pointed straight ahead (the arm's
  start pose), by that angle, at :data:`TURN_RATE` at most.
"""

from __future__ import annotations

import math
from collections.abc import Sequence

import numpy as np

from modelctl.kinematics import omni

#: the largest singular value of A may exceed the second by this factor at most
ISOTROPY = 1.5
#: the probes' displacements A ΔP leaves unexplained, relative to their size, at most
RESIDUAL = 0.4
#: damping of the hand's inverse kinematics, m/rad (the Omni's singular values in its
#: workspace are 0.05-0.27 m/rad; near its singular poses the hand slows, as a person's)
HAND_DAMPING = 0.01

#: the steepest the person points the stylus, rad below the horizontal
STEEPEST = 1.4
#: how fast the person turns the stylus to a new attitude, rad/s
TURN_RATE = 1.0

Vec = tuple[float, float, float]


def point(s: Sequence[float]) -> np.ndarray:
    """P (3,), m, device frame, of the armature joints (θ1, θ2, θ3 − θ2)."""
    return omni.fk((s[0], s[1], s[1] + s[2]))


def fit_cartesian(stylus_steps: np.ndarray, tip_steps: np.ndarray) -> np.ndarray | None:
    """A (3×3) with tip_steps ≈ A stylus_steps (both (3, n), n >= 3 probes) if it maps
    like a turned and scaled copy and explains them (module docstring); else None."""
    X, Y = np.asarray(stylus_steps, dtype=float), np.asarray(tip_steps, dtype=float)
    if X.shape != Y.shape or X.shape[0] != 3 or X.shape[1] < 3:
        return None
    gram = X @ X.T
    if np.linalg.cond(gram) > 1e8:
        return None                       # the probes did not span the three directions
    A = Y @ X.T @ np.linalg.inv(gram)
    sv = np.linalg.svd(A, compute_uv=False)
    if not (sv[1] > 0 and sv[0] / sv[1] <= ISOTROPY and np.linalg.det(A) > 0):
        return None
    unexplained = float(np.linalg.norm(Y - A @ X)) / max(float(np.linalg.norm(Y)), 1e-12)
    return A if unexplained <= RESIDUAL else None


class CartesianHand:
    """The hand's Cartesian side; ``direction``: the stylus axis to hold (device frame)."""

    def __init__(self, direction: Sequence[float], roll: float,
                 level: Sequence[float] | None = None) -> None:
        d = np.asarray(direction, dtype=float)
        self.direction = d / float(np.linalg.norm(d))
        self.goal = self.direction.copy()
        self.roll = float(roll)
        #: the stylus axis when the cutter pointed straight ahead (the first engage)
        self.level = (self.direction.copy() if level is None
                      else np.asarray(level, dtype=float) / float(np.linalg.norm(level)))

    def aim(self, approach: float) -> None:
        """Tilt the stylus (over the next moments) ``approach`` rad further down than it
        was when the cutter pointed straight ahead."""
        x, y, z = (float(v) for v in self.level)
        elevation = math.asin(max(-1.0, min(1.0, -y))) + approach
        elevation = max(-STEEPEST, min(STEEPEST, elevation))
        h = math.hypot(x, z)
        hx, hz = (x / h, z / h) if h > 0 else (0.0, -1.0)
        ce = math.cos(elevation)
        self.goal = np.array((ce * hx, -math.sin(elevation), ce * hz))

    def turn(self, dt: float) -> None:
        """Turn the held direction toward the aimed one, at most TURN_RATE · dt."""
        d, g = self.direction, self.goal
        c = max(-1.0, min(1.0, float(d @ g)))
        angle = math.acos(c)
        limit = TURN_RATE * dt
        if angle <= limit:
            self.direction = g.copy()
            return
        w = g - c * d
        w /= float(np.linalg.norm(w))
        self.direction = math.cos(limit) * d + math.sin(limit) * w

    def joint_velocity(self, s: Sequence[float], u: np.ndarray) -> Vec:
        """(θ̇1, θ̇2, θ̇3 − θ̇2) that move P at ``u`` (m/s): (JᵀJ + μ²I)⁻¹ Jᵀ u."""
        J = omni.jacobian((s[0], s[1], s[1] + s[2]))
        w = np.linalg.solve(J.T @ J + HAND_DAMPING ** 2 * np.eye(3), J.T @ u)
        return (float(w[0]), float(w[1]), float(w[2] - w[1]))

    def gimbal(self, theta1: float, theta3: float) -> tuple[float, float]:
        """(θ4, θ5) that point the stylus along the held direction with the armature at
        θ1 and the absolute θ3: −d = Ry(−θ1) Rx(π/2 − θ3) (−sin θ4 cos θ5, cos θ4 cos θ5,
        sin θ5) solved for θ4, θ5."""
        x, y, z = (-float(v) for v in self.direction)          # y_pen = −d
        c1, s1 = math.cos(theta1), math.sin(theta1)
        c3, s3 = math.cos(theta3), math.sin(theta3)
        wx, wy, wz = c1 * x + s1 * z, y, -s1 * x + c1 * z           # Ry(θ1)
        vx, vy, vz = wx, s3 * wy + c3 * wz, -c3 * wy + s3 * wz      # Rx(θ3 − π/2)
        return math.atan2(-vx, vy), math.asin(max(-1.0, min(1.0, vz)))
