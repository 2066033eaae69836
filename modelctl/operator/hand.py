"""``CompliantHand``: the simulated operator's hand on the stylus, displaced by the force
the master renders (issue 19: the simulated master and the scripted operator feel it).

A hand holding a pen-like stylus is not a position source: the device's force moves the
stylus away from where the person means it to be, against the grasp's stiffness ``k``,
damping ``b`` and the effective mass ``m`` of hand and stylus (a linear impedance per
axis, the usual model of a human grasp on an impedance-type haptic device). And the person
answers what they feel, after their reaction time τ, in two ways:

- they stop pushing into the force: of the motion their intent makes against it (along
  −n, n = F̂(t−τ)), the fraction w = min(1, |F(t−τ)| / ``hold``) is given up (a light
  touch slows the hand a little, a push of ``hold`` newtons stops it);
- they give way to it: the set point r of the grasp drifts toward where the force has put
  the stylus, with time constant :data:`YIELD`, so a sustained push of F moves the stylus
  on at about F / (k · YIELD) (1 N: 11 mm/s).

With no force felt, r relaxes back to the intent (time constant :data:`RELEASE`). With x
the stylus's displacement from the intent (device frame, m), F the rendered force (N) and
P the intent's point,

    m ẍ + b ẋ + k (x − r) = F,
    ṙ = −w · min(0, Ṗ·n) · n + (x − r) / YIELD      (while a force is felt).

Each call of :meth:`step` advances x over the time since the last call with F and r held
(the exact solution of the linear system over the interval, not an Euler step: the same
displacement whether the device is read at 1 kHz or at the loop's 100 Hz); a gap longer
than :data:`MAX_GAP` (a paused clock) restarts at rest. The displacement is bounded by
:data:`MAX_DISPLACEMENT` (the hand does not let the stylus go).

The default grasp (``OperatorSkill.hand_*``) is k = 300 N/m, b = 8 N·s/m, m = 0.2 kg: a
relaxed pen grasp, of the order of the impedances reported for stylus grasps on
Phantom-class devices (stiffness of a few hundred N/m, damping of a few N·s/m, an effective
mass of a few hundred grams). They are a model choice, not measured here; their effect on a
simulated study is measured in ``docs/teleop.md``. With them the grasp's own resonance is
6.2 Hz, damping ratio 0.52, and the 2 N clamp of ``[feedback]`` displaces the stylus by
6.7 mm; ``hold`` = 2 N: at the clamp the person stops pushing.
"""

from __future__ import annotations

import math

import numpy as np

from modelctl.operator.history import Follower, TimedRing
from modelctl.operator.skill import OperatorSkill

#: a gap between two steps longer than this (s) restarts the hand at rest
MAX_GAP = 0.5
#: the largest displacement of the stylus from the operator's intent, m
MAX_DISPLACEMENT = 0.05
#: with no force felt, the grasp's set point relaxes back to the intent with this time
#: constant, s
RELEASE = 0.5
#: a force below this (N) is not felt
FELT = 0.02
#: time constant of giving way to a force felt, s (about the reaction time: the person
#: lets the stylus go where it is pushed within a few tenths of a second)
YIELD = 0.3


class CompliantHand:
    """The grasp of the module docstring. ``stiffness`` N/m, ``damping`` N·s/m, ``mass`` kg,
    ``reaction_time`` s, ``hold`` N."""

    def __init__(self, stiffness: float = 300.0, damping: float = 8.0, mass: float = 0.2,
                 reaction_time: float = 0.2, hold: float = 2.0) -> None:
        for name, v in (("stiffness", stiffness), ("damping", damping), ("mass", mass),
                        ("hold", hold)):
            if not (math.isfinite(v) and v > 0):
                raise ValueError(f"hand {name} {v!r} must be a positive number")
        if not (math.isfinite(reaction_time) and reaction_time >= 0):
            raise ValueError(f"hand reaction time {reaction_time!r} s must be >= 0")
        self.k, self.b, self.m = float(stiffness), float(damping), float(mass)
        self.reaction_time = float(reaction_time)
        self.hold = float(hold)
        self.omega = math.sqrt(self.k / self.m)
        self.zeta = self.b / (2.0 * math.sqrt(self.k * self.m))
        #: the stylus's displacement from the operator's intent (m, device frame), its
        #: velocity (m/s) and the grasp's set point r (m): reused arrays
        self.x = np.zeros(3)
        self.v = np.zeros(3)
        self.r = np.zeros(3)
        self._t: float | None = None
        self._dt = -1.0
        self._abcd = (1.0, 0.0, 0.0, 1.0)
        self._intent = (0.0, 0.0, 0.0)
        self._felt = TimedRing(4096, 3)
        self._seen = Follower(self._felt)

    @classmethod
    def from_skill(cls, skill: OperatorSkill) -> CompliantHand:
        """The hand of an operator's skill (its ``hand_*`` fields and reaction time)."""
        return cls(stiffness=skill.hand_stiffness, damping=skill.hand_damping,
                   mass=skill.hand_mass, reaction_time=skill.reaction_time,
                   hold=skill.hand_hold)

    def step(self, t: float, force: np.ndarray, intent: tuple[float, float, float]
             ) -> np.ndarray:
        """Advance to time ``t`` (s) under ``force`` (N, device frame), held since the last
        step, with the operator's intent at point ``intent`` (m, device frame); returns the
        displacement x (the reused array)."""
        f0, f1, f2 = float(force[0]), float(force[1]), float(force[2])
        last = self._t
        self._t = t
        before = self._intent
        self._intent = intent
        if last is None or not 0.0 <= t - last <= MAX_GAP:
            self.x[:] = 0.0
            self.v[:] = 0.0
            self.r[:] = 0.0
            self._felt.push(t, (f0, f1, f2))
            return self.x
        dt = t - last
        x, v, r = self.x, self.v, self.r
        felt = self._seen.at(t - self.reaction_time)
        n0, n1, n2 = felt if felt is not None else (0.0, 0.0, 0.0)
        mag = math.sqrt(n0 * n0 + n1 * n1 + n2 * n2)
        if mag > FELT:
            # the intent's motion into the force felt: given up by the fraction |F|/hold
            into = ((intent[0] - before[0]) * n0 + (intent[1] - before[1]) * n1
                    + (intent[2] - before[2]) * n2) / mag
            w = min(1.0, mag / self.hold)
            if into < 0.0:
                give = -into * w / mag
                r[0] += give * n0
                r[1] += give * n1
                r[2] += give * n2
            drift = 1.0 - math.exp(-dt / YIELD)
            for i in range(3):
                r[i] += (x[i] - r[i]) * drift
        else:
            r *= math.exp(-dt / RELEASE)
        if dt != self._dt:                       # the same interval: the same transition
            self._dt = dt
            self._abcd = self._transition(dt)
        a, bx, c, d = self._abcd
        k = self.k
        for i, fi in enumerate((f0, f1, f2)):
            u = fi / k + float(r[i])             # the equilibrium under F and r
            y0, v0 = float(x[i]) - u, float(v[i])
            x[i] = u + a * y0 + bx * v0
            v[i] = c * y0 + d * v0
        for arr in (x, r):
            nrm = math.sqrt(float(arr.dot(arr)))
            if nrm > MAX_DISPLACEMENT:
                arr *= MAX_DISPLACEMENT / nrm
        self._felt.push(t, (f0, f1, f2))
        return x

    def _transition(self, dt: float) -> tuple[float, float, float, float]:
        """The exact transition of y'' + 2ζω y' + ω² y = 0 over ``dt``:
        (y, y') ← (a y + b y', c y + d y')."""
        w, z = self.omega, self.zeta
        if z < 1.0:
            wd = w * math.sqrt(1.0 - z * z)
            e = math.exp(-z * w * dt)
            cs, sn = math.cos(wd * dt), math.sin(wd * dt)
            return (e * (cs + z * w / wd * sn), e * sn / wd,
                    -e * w * w / wd * sn, e * (cs - z * w / wd * sn))
        if z == 1.0:
            e = math.exp(-w * dt)
            return e * (1.0 + w * dt), e * dt, -e * w * w * dt, e * (1.0 - w * dt)
        s = w * math.sqrt(z * z - 1.0)
        s1, s2 = -z * w + s, -z * w - s
        e1, e2 = math.exp(s1 * dt), math.exp(s2 * dt)
        k = 1.0 / (s1 - s2)
        return (k * (s1 * e2 - s2 * e1), k * (e1 - e2),
                k * s1 * s2 * (e2 - e1), k * (s1 * e1 - s2 * e2))
