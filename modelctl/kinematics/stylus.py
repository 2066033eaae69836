"""What the Phantom Omni's stylus says in Cartesian terms: its point, its direction, its roll.

From one reading θ1 … θ6 (the raw convention of :class:`modelctl.seams.MasterState`, θ3 the
absolute lower-arm angle):

- the stylus point P is the gimbal centre of eq. 3.1, :func:`modelctl.kinematics.omni.fk`
  (device frame, m): the three gimbal axes meet there, so it depends on θ1 … θ3 only;
- the pointing direction d, a unit vector in the device frame from the gimbal centre
  toward the stylus's tip: ``urdf/phantom_omni.urdf`` draws the stylus body along −y of
  link ``pen`` from the gimbal centre, so d = −y_pen, with y_pen the y axis of the chain
  Ry(−θ1) Rx(−θ2) · Rx(π/2) Rx(−(θ3 − θ2)) · Rz(θ4) Rx(θ5) of its joints, in closed form
  below: y_pen = Ry(−θ1) Rx(π/2 − θ3) (−sin θ4 cos θ5, cos θ4 cos θ5, sin θ5); the roll θ6
  turns the stylus about that axis and leaves it alone. With the gimbal at its inkwell
  angles and the armature in the middle of its range the tip points away from the user
  and 18° down, a pen's grip. ``tests/strategies/test_stylus.py`` checks d against
  Pinocchio on the URDF (whose gimbal zero offsets are unverified on a device);
- the roll: θ6, the twist of the stylus about its own axis between the fingers.

:class:`ViewFrame` turns device-frame vectors into the arm's base frame as the operator or a
camera sees the arm: the device's x (right), y (up) and z (toward the user) become the
view's right, up and backward. Defaults: an operator behind the arm looking along +x, so
stylus right → cutter to −y, stylus up → up, stylus away from you → away from you (+x).

Plain floats (this runs every cycle).
"""

from __future__ import annotations

import math

Vec3 = tuple[float, float, float]


def stylus_direction(theta: object) -> Vec3:
    """The stylus axis d (unit, toward the tip), device frame, for θ1 … θ5 (θ3 absolute;
    θ2 cancels: the lower arm's elevation is θ3 alone)."""
    t1, t3 = float(theta[0]), float(theta[2])  # type: ignore[index]
    t4, t5 = float(theta[3]), float(theta[4])  # type: ignore[index]
    c1, s1 = math.cos(t1), math.sin(t1)
    c3, s3 = math.cos(t3), math.sin(t3)
    c4, s4 = math.cos(t4), math.sin(t4)
    c5, s5 = math.cos(t5), math.sin(t5)
    x, y, z = -s4 * c5, c4 * c5, s5
    y, z = s3 * y - c3 * z, c3 * y + s3 * z          # Rx(π/2 − θ3)
    return (s1 * z - c1 * x, -y, -s1 * x - c1 * z)   # −Ry(−θ1) (…): toward the tip


class ViewFrame:
    """The rotation from the Omni's device frame to the arm's base frame for a view looking
    along azimuth ``yaw`` (rad, about the vertical from +x toward +y) and ``pitch`` rad below
    the horizontal (a camera above the table looking down): device x → the view's right,
    y → its up, z → backward (toward the viewer)."""

    __slots__ = ("R", "pitch", "yaw")

    def __init__(self, yaw: float = 0.0, pitch: float = 0.0) -> None:
        if not (math.isfinite(yaw) and math.isfinite(pitch) and abs(pitch) < math.pi / 2):
            raise ValueError("the view's yaw must be finite and its pitch within ±π/2 rad")
        self.yaw, self.pitch = float(yaw), float(pitch)
        cy, sy, cp, sp = math.cos(yaw), math.sin(yaw), math.cos(pitch), math.sin(pitch)
        forward = (cp * cy, cp * sy, -sp)
        right = (sy, -cy, 0.0)
        up = (right[1] * forward[2] - right[2] * forward[1],
              right[2] * forward[0] - right[0] * forward[2],
              right[0] * forward[1] - right[1] * forward[0])
        back = (-forward[0], -forward[1], -forward[2])
        #: rows of the 3×3 rotation (arm ← device): columns are right, up, back
        self.R = tuple((right[i], up[i], back[i]) for i in range(3))

    def apply(self, v: Vec3) -> Vec3:
        """``R v``: a device-frame vector in the arm's base frame."""
        (a, b, c), (d, e, f), (g, h, i) = self.R
        return (a * v[0] + b * v[1] + c * v[2], d * v[0] + e * v[1] + f * v[2],
                g * v[0] + h * v[1] + i * v[2])
