"""Hybrid position-position / position-speed command (thesis §1.3, after its reference [4],
Farkhatdinov & Ryu 2007), with manual or automatic switching and clutching.

Two modes:

- position-position (PP): every joint as PPC (:mod:`strategies.ppc`, eq. 6.2-6.3 with the
  clutch offset), the base with gain k1;
- position-speed (PS): BPSC's rate mode for the base (eq. 6.5, :mod:`strategies.bpsc`): the
  waist's displacement from where PS began sets the base's speed, joints 2-5 stay PP. Rate
  only on the base, as in the thesis's BPSC: it is the one joint whose travel (up to
  ±180°) the Omni's waist (±55°) cannot cover; the pitch joints' task spans fit the Omni's
  range in PP (``docs/strategies.md``), and a rate mode on them near the table would drive
  the cutter down with the stylus held still.

Switching (``switching = "auto"``, [4]'s automatic mode): PP when the master moves slowly
or the arm is near an obstacle, PS when the operator swings the stylus fast and the arm is
clear. With hysteresis on both signals so that it does not chatter:

- master speed: the waist's |dθm1/dt|, low-passed (:mod:`strategies.master_speed`,
  ``speed_filter`` s). PP → PS when it exceeds ``speed_on`` and clearance > ``far``.
- PS → PP when the waist is slow (< ``speed_off``) AND back within ``return_band`` of the
  angle where PS began. In PS the stylus is a joystick: held still off-centre it means
  "keep turning", so slowness alone cannot end PS; bringing the stylus back to the centre
  (where eq. 6.5's speed is ~0: 0.45 % of θ̇max at 0.1 rad with Δθmax = 0.5) and holding it
  there does. Either mode ends in PP at once when ``SlaveState.clearance`` (the smallest
  margin of the table, self-collision and scene rules) falls below ``near``; PS is allowed
  again only above ``far``.

``switching = "manual"`` ([4]'s manual mode): the MODE button (``modelctl.seams.MODE``, a
third button or a foot switch) held → PS, released → PP; the clearance rule still forces
PP near an obstacle (a safety override the operator cannot switch off).

No jump at a switch: at every switch the offsets are re-captured from the last command,
q_engage ← q_last, u_engage ← u, waist centre ← θm1, so the command continues from where
it was; the per-cycle change is then bounded by the mode's own motion (|K|·|Δu| in PP,
θ̇max·dt in PS).
"""

from __future__ import annotations

from collections.abc import Mapping
from typing import Any

import numpy as np

from modelctl.errors import ConfigError
from modelctl.model import RobotModel
from modelctl.seams import MODE, MasterState, SlaveState
from strategies import params as sp
from strategies.bpsc import MAX_LEAD, BaseRate, speed_from_table
from strategies.master_speed import FilteredSpeed
from strategies.ppc import DEFAULT_GAINS, PositionPosition
from strategies.speed import SpeedFunction

PP = "position-position"
PS = "position-speed"
SWITCHING = ("auto", "manual")


class Hybrid(PositionPosition):
    """PP / PS (base rate) with manual or automatic switching (module docstring)."""

    name = "hybrid"

    def __init__(self, model: RobotModel, gains: np.ndarray, speed: SpeedFunction, *,
                 switching: str = "auto", speed_on: float = 0.8, speed_off: float = 0.2,
                 speed_filter: float = 0.05, return_band: float = 0.1, near: float = 0.05,
                 far: float = 0.08, max_lead: float = MAX_LEAD) -> None:
        super().__init__(model, gains)
        if switching not in SWITCHING:
            raise ValueError(f"switching must be one of {SWITCHING}")
        if not (0 <= speed_off < speed_on and 0 <= near < far and return_band > 0):
            raise ValueError("need speed_off < speed_on, near < far, return_band > 0")
        self.base = BaseRate(speed, float(np.sign(gains[0]) or 1.0), max_lead)
        self.switching = switching
        self.speed_on, self.speed_off = speed_on, speed_off
        self.return_band, self.near, self.far = return_band, near, far
        self.master_speed = FilteredSpeed(speed_filter)
        self.mode = PP
        #: number of mode switches since engage (for the run log)
        self.switches = 0

    def engage(self, master: MasterState, slave: SlaveState) -> None:
        super().engage(master, slave)
        self.master_speed.reset(master.joints[0])
        self.base.recapture(master.joints[0], slave.q_sent[0])
        self.mode = PP

    def _next_mode(self, master: MasterState, slave: SlaveState, speed: float) -> str:
        clearance = slave.clearance
        if clearance < self.near:
            return PP
        if self.switching == "manual":
            if master.buttons & MODE:
                return PS if (self.mode == PS or clearance > self.far) else PP
            return PP
        if self.mode == PP:
            return PS if (speed > self.speed_on and clearance > self.far) else PP
        back = abs(float(master.joints[0]) - self.base.centre) <= self.return_band
        return PP if (speed < self.speed_off and back) else PS

    def master_jacobian(self, master: MasterState, slave: SlaveState, out: np.ndarray
                        ) -> bool:
        """As PPC in PP mode; in PS mode the base as a rate axis (force feedback)."""
        if not super().master_jacobian(master, slave, out):
            return False
        if self.mode == PS:
            out[0, 0] = self.base.rate_gain()
        return True

    def command(self, master: MasterState, slave: SlaveState, dt: float) -> np.ndarray:
        if not self.engaged:
            return super().command(master, slave, dt)
        speed = self.master_speed.step(master.joints[0], dt)
        mode = self._next_mode(master, slave, speed)
        if mode != self.mode:           # continue from the last command: no jump
            self.recapture(master, self._out)
            self.base.recapture(master.joints[0], self._out[0])
            self.mode = mode
            self.switches += 1
        out = self.position(master, self._out)
        lower, upper = self._bounds(slave)
        np.clip(out, lower, upper, out=out)
        if self.mode == PS:
            out[0] = self.base.step(master.joints[0], dt, lower[0], upper[0], slave.q_sent[0])
        return out


def create(model: RobotModel, params: Mapping[str, Any], where: str) -> Hybrid:
    """Hybrid PP / base-rate PS, switched by a button or by master speed and obstacle distance."""
    t = sp.table("hybrid", params, where)
    k = sp.gains(t, model, DEFAULT_GAINS)
    if k[0] == 0.0:
        raise ConfigError(f"{t.path}: [{t.section}] gains[0] = 0: the base needs a non-zero "
                          "gain (its sign is also the direction of the speed mode)")
    speed = speed_from_table(t, model)
    switching = t.string("switching", "auto") or "auto"
    if switching not in SWITCHING:
        raise ConfigError(f"{t.path}: [{t.section}] switching = {switching!r} is unknown; use "
                          f"{' or '.join(repr(s) for s in SWITCHING)}")
    kw = {key: t.number_or(key, default, minimum=0.0) for key, default in (
        ("speed_on", 0.8), ("speed_off", 0.2), ("return_band", 0.1), ("near", 0.05),
        ("far", 0.08))}
    kw["speed_filter"] = t.number_or("speed_filter", 0.05, positive=True)
    kw["max_lead"] = t.number_or("max_lead", MAX_LEAD, positive=True)
    if kw["return_band"] <= 0.0:
        raise ConfigError(f"{t.path}: [{t.section}] return_band must be positive (rad)")
    for low, high in (("speed_off", "speed_on"), ("near", "far")):
        if not kw[low] < kw[high]:
            raise ConfigError(f"{t.path}: [{t.section}] {low} = {kw[low]} must be less than "
                              f"{high} = {kw[high]} (the hysteresis band)")
    t.done()
    return Hybrid(model, k, speed, switching=switching, **kw)
