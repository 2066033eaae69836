"""A simulated Phantom Omni: the §3 kinematic model, its joint ranges, two stylus buttons.

Whoever drives it (a test, a scripted operator) poses it, and the loop reads it on the
loop's clock (:class:`modelctl.clock.SimClock` in simulation, so a session is
deterministic and runs faster than real time):

- :meth:`SimOmni.set_joints` -- six raw angles θ1 … θ6 (or three armature angles θ1 … θ3),
  :meth:`SimOmni.set_armature` -- θ1 … θ3 as three floats (the cheap per-cycle setter),
- :meth:`SimOmni.set_stylus` -- the stylus point P (gimbal centre), m, in the OpenHaptics
  device frame (x right, y up, z toward the user), solved by the closed-form IK of
  eq. 3.2–3.11 (``modelctl.kinematics.omni.ik_batch``);
- :meth:`SimOmni.press`, :meth:`SimOmni.release`, :meth:`SimOmni.set_buttons` -- the
  bit mask of :data:`modelctl.seams.DEADMAN` (white, button 2) and :data:`~modelctl.seams.CUT`
  (blue/grey, button 1).

Joint targets are clamped into the ranges of device-facts §6.4 (:mod:`.omni_ranges`), as the
mechanical stops would hold the real arm; the setters return whether they clamped. A point
out of the armature's reach is first pulled onto the reach sphere about the shoulder, along
the line to the shoulder. :meth:`SimOmni.stylus` gives P back by the FK of eq. 3.1.

Convention: ``read().joints`` is the raw convention of :class:`modelctl.seams.MasterState`
for the Omni, θ1 waist, θ2 shoulder, θ3 the ABSOLUTE lower-arm angle, θ4 … θ6 gimbal yaw,
pitch, roll (Touch convention), rad; it is held internally in the same convention, so
nothing is converted. SI units throughout: the device's millimetres appear nowhere here.

Optional sensor realism (off by default; device-facts §6.4, status U/I): the armature
angles are quantised to ``quantum`` rad (≈ 4e-4 rad, the 0.055 mm resolution at the 135 mm
links), and the gimbal angles get Gaussian noise of ``gimbal_noise`` rad (≈ 1e-3 rad, the
potentiometers) from a seeded :class:`numpy.random.Generator`, one draw per ``read()``: the
same seed and the same sequence of calls give the same readings.

With motors (:meth:`SimOmni.enable_force`) the device renders the loop's force, and a
hand that holds the stylus (:meth:`SimOmni.hold`, e.g.
:class:`modelctl.operator.hand.CompliantHand`) is displaced by it: at each reading the hand
is advanced under the force rendered at the one before, and its displacement x (m, device
frame) moves the armature from the pose it was given, by the damped inverse of the §3
Jacobian (Δθ = Jᵀ (J Jᵀ + λ² I)⁻¹ x, :data:`HAND_DAMPING`), inside the joint ranges.
Without a hand the pose is exactly the one given, force or not.

Depends only on ``modelctl.seams`` and the pure-numpy ``modelctl.kinematics.omni``.
"""

from __future__ import annotations

import math
import threading
from typing import Protocol

import numpy as np

from modelctl.kinematics.omni import (
    THESIS,
    OmniGeometry,
    fk,
    fk_scalar,
    ik_batch,
    jacobian_scalar,
)
from modelctl.seams import Clock, MasterState

from .errors import MasterInputError
from .force import ForceLimits, ForceOutput, StylusVelocity
from .omni_ranges import HOME, TOUCH_RANGES, OmniRanges

#: armature quantisation of the realistic simulation, rad (device-facts §6.4)
QUANTUM = 4e-4
#: gimbal noise (standard deviation) of the realistic simulation, rad (device-facts §6.4)
GIMBAL_NOISE = 1e-3
#: the highest button mask OpenHaptics reports (HD_DEVICE_BUTTON_1 … _4)
MAX_BUTTONS = 0xF
#: λ of the damped inverse that turns a hand's displacement into joint angles, m: small
#: against the Jacobian's entries (about 0.13 m/rad at home), so away from the armature's
#: singular poses the displacement is followed to within (λ/σ)² ≈ 0.15 %
HAND_DAMPING = 0.005


class Hand(Protocol):
    """What holds the stylus of a :class:`SimOmni` with motors."""

    def step(self, t: float, force: np.ndarray, intent: tuple[float, float, float]
             ) -> np.ndarray:
        """Advance to ``t`` under ``force`` (N, device frame) with the stylus meant to be at
        ``intent`` (m, device frame); the stylus's displacement from there (m)."""


class SimOmni:
    """A simulated Omni on ``clock``. ``realistic=True`` turns on the default quantisation
    and gimbal noise (or give ``quantum`` / ``gimbal_noise`` in rad)."""

    n_joints = 6

    def __init__(self, clock: Clock, *, theta: object = HOME, buttons: int = 0,
                 ranges: OmniRanges = TOUCH_RANGES, geometry: OmniGeometry = THESIS,
                 realistic: bool = False, quantum: float | None = None,
                 gimbal_noise: float | None = None, seed: int = 0) -> None:
        self._clock = clock
        self.ranges = ranges
        self.geometry = geometry
        self.quantum = float(QUANTUM if quantum is None and realistic else quantum or 0.0)
        self.gimbal_noise = float(GIMBAL_NOISE if gimbal_noise is None and realistic
                                  else gimbal_noise or 0.0)
        if not (self.quantum >= 0 and self.gimbal_noise >= 0):
            raise MasterInputError("simulated Omni: quantum and gimbal_noise must be >= 0 rad")
        self._rng = np.random.default_rng(seed)
        self._lock = threading.Lock()
        self._theta = np.empty(6)
        self._buttons = 0
        self._noise = np.empty(3)
        self._state = MasterState(0.0, np.empty(6), 0)
        self._shoulder = np.array([0.0, geometry.L3, -geometry.L4])
        #: the simulated motors (:meth:`enable_force`; None: an input device only)
        self.force: ForceOutput | None = None
        self._velocity = StylusVelocity()
        self._rendered = np.zeros(3)
        #: what holds the stylus (:meth:`hold`; None: the pose is the one given)
        self.hand: Hand | None = None
        self._J = np.empty((3, 3))
        self.set_joints(theta)
        self.set_buttons(buttons)

    # -- posing ---------------------------------------------------------------------------
    def set_joints(self, theta: object) -> bool:
        """Set θ1 … θ6 (raw, θ3 absolute), or θ1 … θ3 keeping the gimbal; rad. Returns True
        when a value was clamped into the ranges."""
        t = np.asarray(theta, dtype=float)
        if t.shape not in ((6,), (3,)) or not np.all(np.isfinite(t)):
            raise MasterInputError(
                f"simulated Omni: joints must be 3 or 6 finite angles in rad, got {t.tolist()}")
        with self._lock:
            target = self._theta.copy()
            target[:t.shape[0]] = t
            _, clamped = self.ranges.clamp(target, out=self._theta)
        return clamped

    def set_armature(self, theta1: float, theta2: float, theta3: float) -> None:
        """Set θ1, θ2 and the absolute θ3 (rad) as floats, keeping the gimbal: what
        :meth:`set_joints` does with three angles, for a driver that poses the hand every
        cycle (the scripted operator), without building arrays. The clamp is that of
        :meth:`OmniRanges.clamp` with the same arithmetic (θ1 and θ2 into their ranges,
        then the relative elbow θ3 − θ2 against the clamped θ2), so the pose is the same
        bit for bit; whether it clamped is not reported."""
        if not (math.isfinite(theta1) and math.isfinite(theta2) and math.isfinite(theta3)):
            raise MasterInputError(
                "simulated Omni: joints must be finite angles in rad, got "
                f"{[float(theta1), float(theta2), float(theta3)]}")
        t1, t2, rel = self._clamp_armature(theta1, theta2, theta3)
        with self._lock:
            theta = self._theta
            theta[0] = t1
            theta[1] = t2
            theta[2] = t2 + rel

    def set_stylus(self, p: object) -> bool:
        """Put the stylus point P at ``p`` (x, y, z), m, device frame, by the IK of
        eq. 3.2–3.11; the gimbal keeps its angles. Returns True when the point was out of
        reach or the solution was clamped into the joint ranges (then :meth:`stylus`
        tells where P went)."""
        arr = np.asarray(p, dtype=float)
        if arr.shape != (3,) or not np.all(np.isfinite(arr)):
            raise MasterInputError(
                f"simulated Omni: the stylus point must be 3 finite numbers (x, y, z in m), "
                f"got {arr.tolist()}")
        g = self.geometry
        d = arr - self._shoulder
        r = float(np.linalg.norm(d))
        r_max = (g.L1 + g.L2) * (1 - 1e-9)
        r_min = abs(g.L1 - g.L2) + 1e-9
        pulled = False
        if r > r_max or r < r_min:
            direction = d / r if r > 0 else np.array([0.0, 0.0, 1.0])
            arr = self._shoulder + direction * min(max(r, r_min), r_max)
            pulled = True
        theta, ok = ik_batch(arr, g)
        if not ok:  # cannot happen after pulling onto the reach sphere; never pass NaN on
            raise MasterInputError(f"simulated Omni: no IK solution for {arr.tolist()} m")
        return self.set_joints(theta) or pulled

    def set_buttons(self, mask: int) -> None:
        """Set the whole button mask (bits :data:`~modelctl.seams.DEADMAN`,
        :data:`~modelctl.seams.CUT`)."""
        mask = self._check_bits(mask)
        with self._lock:
            self._buttons = mask

    def press(self, bits: int) -> None:
        """Press the buttons in ``bits`` (the others keep their state)."""
        bits = self._check_bits(bits)
        with self._lock:
            self._buttons |= bits

    def release(self, bits: int) -> None:
        """Release the buttons in ``bits``."""
        bits = self._check_bits(bits)
        with self._lock:
            self._buttons &= ~bits

    @staticmethod
    def _check_bits(bits: int) -> int:
        if isinstance(bits, bool) or not isinstance(bits, int | np.integer) \
                or not 0 <= bits <= MAX_BUTTONS:
            raise MasterInputError(
                f"simulated Omni: button bits must be an integer mask 0 … {MAX_BUTTONS}, "
                f"got {bits!r}")
        return int(bits)

    # -- reading --------------------------------------------------------------------------
    @property
    def joints(self) -> np.ndarray:
        """A copy of the exact (noise-free) raw angles θ1 … θ6, rad."""
        with self._lock:
            return self._theta.copy()

    @property
    def buttons(self) -> int:
        return self._buttons

    def stylus(self) -> np.ndarray:
        """The stylus point P (3,), m, device frame, of the exact angles (eq. 3.1)."""
        with self._lock:
            return fk(self._theta[:3], self.geometry)

    def reachable(self, p: object) -> np.ndarray | bool:
        """The workspace check: can P = ``p`` (m) be reached inside the joint ranges?"""
        return self.ranges.reachable(p, self.geometry)

    def read(self) -> MasterState:
        """The reading at the clock's now. The same :class:`MasterState` object is returned
        and overwritten by every call (copy what you keep)."""
        s = self._state
        j = s.joints
        with self._lock:
            j[:] = self._theta
            s.buttons = self._buttons
            s.time = self._clock.now()
        if self.hand is not None and self.force is not None:   # the force moved the stylus
            intent = fk_scalar(j[0], j[1], j[2], self.geometry)
            self._displace(j, self.hand.step(s.time, self._rendered, intent))
        if self.quantum > 0:
            a = j[:3]
            np.divide(a, self.quantum, out=a)
            np.rint(a, out=a)
            np.multiply(a, self.quantum, out=a)
        if self.gimbal_noise > 0:
            self._rng.standard_normal(out=self._noise)
            self._noise *= self.gimbal_noise
            j[3:] += self._noise
        if self.force is not None:       # the servo tick of the simulated device's motors
            v = self._velocity.update(s.time, *fk_scalar(j[0], j[1], j[2], self.geometry))
            self._rendered[:] = self.force.tick(s.time, v, s.deadman)
        return s

    def hold(self, hand: Hand | None) -> None:
        """Let ``hand`` hold the stylus (None: nobody; see the module docstring)."""
        self.hand = hand

    def _displace(self, j: np.ndarray, x: np.ndarray) -> None:
        """Move the armature of reading ``j`` by the stylus displacement ``x`` (the damped
        inverse of the module docstring, in floats), then into the ranges."""
        x0, x1, x2 = float(x[0]), float(x[1]), float(x[2])
        if x0 == 0.0 and x1 == 0.0 and x2 == 0.0:
            return
        J = jacobian_scalar(float(j[0]), float(j[1]), float(j[2]), self._J, self.geometry)
        a, b, c = J.tolist()
        lam = HAND_DAMPING * HAND_DAMPING
        # A = J Jᵀ + λ² I (symmetric), solved by its cofactors
        a00 = a[0] * a[0] + a[1] * a[1] + a[2] * a[2] + lam
        a01 = a[0] * b[0] + a[1] * b[1] + a[2] * b[2]
        a02 = a[0] * c[0] + a[1] * c[1] + a[2] * c[2]
        a11 = b[0] * b[0] + b[1] * b[1] + b[2] * b[2] + lam
        a12 = b[0] * c[0] + b[1] * c[1] + b[2] * c[2]
        a22 = c[0] * c[0] + c[1] * c[1] + c[2] * c[2] + lam
        c00 = a11 * a22 - a12 * a12
        c01 = a02 * a12 - a01 * a22
        c02 = a01 * a12 - a02 * a11
        c11 = a00 * a22 - a02 * a02
        c12 = a01 * a02 - a00 * a12
        c22 = a00 * a11 - a01 * a01
        det = a00 * c00 + a01 * c01 + a02 * c02
        y0 = (c00 * x0 + c01 * x1 + c02 * x2) / det
        y1 = (c01 * x0 + c11 * x1 + c12 * x2) / det
        y2 = (c02 * x0 + c12 * x1 + c22 * x2) / det
        # Δθ = Jᵀ y, then into the ranges as set_armature clamps
        t1, t2, rel = self._clamp_armature(float(j[0]) + a[0] * y0 + b[0] * y1 + c[0] * y2,
                                           float(j[1]) + a[1] * y0 + b[1] * y1 + c[1] * y2,
                                           float(j[2]) + a[2] * y0 + b[2] * y1 + c[2] * y2)
        j[0], j[1], j[2] = t1, t2, t2 + rel

    def _clamp_armature(self, theta1: float, theta2: float, theta3: float
                        ) -> tuple[float, float, float]:
        """θ1, θ2 and the relative elbow θ3 − θ2 clamped into the ranges with the
        arithmetic of :meth:`OmniRanges.clamp` (θ2 first, the elbow against the clamped
        θ2), in floats."""
        (lo1, hi1), (lo2, hi2), (lo3, hi3) = self.ranges.waist, self.ranges.shoulder, \
            self.ranges.elbow
        # min(max(x, lo), hi), spelt out: max(x, lo) is lo only if lo > x, min(m, hi) is
        # hi only if hi < m (as the builtins decide)
        t1 = lo1 if lo1 > theta1 else theta1
        t1 = hi1 if hi1 < t1 else t1
        t2 = lo2 if lo2 > theta2 else theta2
        t2 = hi2 if hi2 < t2 else t2
        rel = theta3 - t2
        rel = lo3 if lo3 > rel else rel
        rel = hi3 if hi3 < rel else rel
        return t1, t2, rel

    # -- the force channel (issue 19) ---------------------------------------------------
    def enable_force(self, limits: ForceLimits) -> None:
        """Give the simulated device motors: it renders what the loop asks within
        ``limits`` (:class:`~.force.ForceOutput`, ticked at every :meth:`read`), and whoever
        holds it reads :meth:`rendered_force`."""
        self.force = ForceOutput(limits)

    def render_force(self, force: np.ndarray, t: float) -> None:
        if self.force is not None:
            self.force.request(force, t)

    def force_off(self, reason: str) -> None:
        if self.force is not None:
            self.force.stop(reason)
            self._rendered[:] = 0.0

    def rendered_force(self) -> np.ndarray:
        """The force the device rendered at the last reading, N, device frame (a reused
        array; zero without motors)."""
        return self._rendered

    def close(self) -> None:
        """Nothing to release but the force."""
        self.force_off("closed")
