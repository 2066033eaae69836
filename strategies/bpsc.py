"""Base-only position-speed command, BPSC (thesis §6.2, eq. 6.5), with clutching.

Joints 2-5 follow the Omni as in PPC (:mod:`strategies.ppc`: q = q_engage + K (u - u_engage)).
The base joint is driven at the speed of eq. 6.5 (:mod:`strategies.speed`) from the waist's
displacement Δθm0 = θm1 - θm1_engage against where the operator engaged, and its command
integrates that speed: q1 ← q1 + s·θ̇s0(Δθm0)·dt, with s = ±1 the sign of the base's
entry of ``gains`` (+1: stylus left → base turns left). The stylus works as a joystick for
the base: held to the left, the arm keeps turning left, faster the further it is held out;
back at the engage angle the base stops. The integrator is clamped to the joint limits
(``SlaveState.lower/upper``), so it does not wind up past them, and it may run at most
``max_lead`` ahead of the configuration the guard last let through (``SlaveState.q_sent``):
while the guard holds the arm (an obstacle, the table), the command stops running away and
the arm does not have to catch up by a large step once the guard lets it move again.

Defaults (``docs/strategies.md``):
- max_speed θ̇max = 0.315 rad/s: 75 % of the PRL-100's 0.42 rad/s velocity limit in the
  URDF (the guard's velocity rule allows 100 %; the margin absorbs the cycle-time jitter),
  about 18 °/s: 120° of base travel in 6.7 s;
- max_displacement Δθmax = 0.5 rad: about half the waist's ±0.96 rad, so that θ̇max is
  reached (98.7 %) with the stylus held 29° out, well before the waist's stop; half speed at
  0.25 rad;
- b = 500, a = 3.10 (the thesis's shape);
- max_lead = 0.3 rad: twice the lag of the smoothed base behind the integrator at full
  speed (θ̇max·dt·(1-α1)/α1 = 0.154 rad with α1 = 0.02 at 100 Hz); a lead smaller than that
  lag would cap the base's speed.
"""

from __future__ import annotations

import math
from collections.abc import Mapping
from typing import Any

import numpy as np

from modelctl.config import _Table
from modelctl.errors import ConfigError
from modelctl.model import RobotModel
from modelctl.seams import MasterState, SlaveState
from strategies import params as sp
from strategies.ppc import DEFAULT_GAINS, PositionPosition
from strategies.speed import A, B, SpeedFunction

#: defaults of the base's speed function (see the module docstring)
MAX_SPEED_FRACTION = 0.75
MAX_DISPLACEMENT = 0.5
DEFAULT_BPSC_GAINS: tuple[float, ...] = (1.0, *DEFAULT_GAINS[1:])
#: how far (rad) the base command may run ahead of the configuration the guard let through
MAX_LEAD = 0.3
#: look-ahead of a rate axis in force feedback, s: a force answers the base motion the
#: operator asks for within the next second (``BaseRate.rate_gain``)
LOOK_AHEAD = 1.0


class BaseRate:
    """The base's rate mode: q1 += s·f(θm1 - θm1_centre)·dt (eq. 6.5), clamped to the
    joint limits and to ``max_lead`` around the configuration the guard last let through
    (anti-windup: while the guard holds the arm, the command does not run away from it).
    A non-finite waist reading leaves the integrator where it is."""

    __slots__ = ("centre", "last_speed", "max_lead", "q", "sign", "speed")

    def __init__(self, speed: SpeedFunction, sign: float, max_lead: float = math.inf) -> None:
        self.speed, self.sign, self.max_lead = speed, sign, max_lead
        self.centre = 0.0
        self.q = 0.0
        self.last_speed = 0.0

    def recapture(self, waist: float, q1: float) -> None:
        self.centre, self.q, self.last_speed = float(waist), float(q1), 0.0

    def rate_gain(self) -> float:
        """How the base's motion answers the waist, for force feedback: eq. 6.5's mean
        slope over its range, θ̇max / Δθmax, times :data:`LOOK_AHEAD` (pushing the waist
        δ further asks for that much more base motion within the next second)."""
        return self.sign * self.speed.max_speed / self.speed.max_displacement * LOOK_AHEAD

    def step(self, waist: float, dt: float, lower: float, upper: float,
             sent: float | None = None) -> float:
        d = float(waist) - self.centre
        if not math.isfinite(d):
            self.last_speed = 0.0
            return self.q
        self.last_speed = self.sign * self.speed(d)
        q = self.q + self.last_speed * dt
        if sent is not None:     # the lead window stops it running further, never pulls back
            if q > sent + self.max_lead and q > self.q:
                q = max(self.q, sent + self.max_lead)
            elif q < sent - self.max_lead and q < self.q:
                q = min(self.q, sent - self.max_lead)
        q = lower if q < lower else upper if q > upper else q
        self.q = q
        return q


class BasePositionSpeed(PositionPosition):
    """BPSC: joints 2-5 as PPC, the base at the speed of eq. 6.5 (integrated)."""

    name = "bpsc"

    def __init__(self, model: RobotModel, gains: np.ndarray, speed: SpeedFunction,
                 max_lead: float = MAX_LEAD) -> None:
        super().__init__(model, gains)
        self.base = BaseRate(speed, float(np.sign(gains[0])), max_lead)

    def engage(self, master: MasterState, slave: SlaveState) -> None:
        super().engage(master, slave)
        self.base.recapture(master.joints[0], slave.q_sent[0])

    def master_jacobian(self, master: MasterState, slave: SlaveState, out: np.ndarray
                        ) -> bool:
        """As PPC, the base's rate axis as :meth:`BaseRate.rate_gain` (force feedback)."""
        if not super().master_jacobian(master, slave, out):
            return False
        out[0, 0] = self.base.rate_gain()
        return True

    def command(self, master: MasterState, slave: SlaveState, dt: float) -> np.ndarray:
        if not self.engaged:
            return super().command(master, slave, dt)
        out = self.position(master, self._out)
        lower, upper = self._bounds(slave)
        np.clip(out, lower, upper, out=out)
        out[0] = self.base.step(master.joints[0], dt, lower[0], upper[0], slave.q_sent[0])
        return out


def speed_from_table(t: _Table, model: RobotModel, joint: int = 0) -> SpeedFunction:
    """``max_speed``, ``max_displacement``, ``b``, ``a`` of a ``[strategy.*]`` table."""
    limit = float(model.velocity_limit[joint])
    default_speed = MAX_SPEED_FRACTION * limit if limit > 0 else 0.3
    max_speed = t.number_or("max_speed", default_speed, positive=True)
    if limit > 0 and max_speed > limit:
        raise ConfigError(f"{t.path}: [{t.section}] max_speed = {max_speed} exceeds the "
                          f"{model.joint_names[joint]} velocity limit {limit} rad/s of the URDF; "
                          "use at most that")
    max_disp = t.number_or("max_displacement", MAX_DISPLACEMENT, positive=True)
    b = t.number_or("b", B, positive=True)
    a = t.number_or("a", A, positive=True)
    if b <= 1.0 or a <= 1.0:
        raise ConfigError(f"{t.path}: [{t.section}] b = {b}, a = {a}: both must be greater "
                          "than 1 (eq. 6.5: c = log b / log a > 0)")
    return SpeedFunction(max_speed, max_disp, b, a)


def base_gains(t: _Table, model: RobotModel) -> np.ndarray:
    k = sp.gains(t, model, DEFAULT_BPSC_GAINS)
    if abs(k[0]) != 1.0:
        raise ConfigError(f"{t.path}: [{t.section}] gains[0] = {k[0]} must be 1 or -1 (the "
                          "base's direction; its speed comes from eq. 6.5)")
    return k


def create(model: RobotModel, params: Mapping[str, Any], where: str) -> BasePositionSpeed:
    """Base-only position-speed (eq. 6.5): the waist steers the base's speed, joints 2-5 as PPC."""
    t = sp.table("bpsc", params, where)
    k = base_gains(t, model)
    speed = speed_from_table(t, model)
    lead = t.number_or("max_lead", MAX_LEAD, positive=True)
    t.done()
    return BasePositionSpeed(model, k, speed, lead)
