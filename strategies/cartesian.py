"""Cartesian command of all five joints (the thesis's §11 outlook), with clutching.

The operator moves the stylus where the cutter should go and points it the way the cutter
should point; the arm follows what it can of that (:mod:`strategies.arm_task`):

- **position**: the stylus point P (the gimbal centre, eq. 3.1) drives the cutter tip,
  scaled and seen from the operator's view (:class:`modelctl.kinematics.stylus.ViewFrame`):
  p* = p_engage + scale · R_view (P − P_engage);
- **approach**: the stylus's elevation below the horizontal (of its axis in the arm's
  frame, φ = asin(−d_z)) drives θd = q2 + q3 + q4: θd* = θd_engage + pitch_gain (φ − φ_engage);
- **roll**: the stylus's twist θ6 drives the wrist roll:
  q5* = q5_engage + roll_gain (θ6 − θ6_engage);
- **dropped**: the stylus's yaw out of the arm's vertical plane (the tool axis always lies
  in it): :attr:`CartesianCommand.dropped_yaw` = asin(d · t̂), t̂ the horizontal normal of
  the plane, rad, each cycle (for the run log).

Everything is captured at the deadman press (clutching, as PPC): the arm does not jump
when the operator engages, and re-centring the stylus with the deadman released covers
more than the Omni's workspace.

**Solving**, every cycle, from the last command q_prev toward the target x*:

1. the closed form (thesis §4) on the elbow branch and reach of the engage pose (q3 >= 0 is
   "up"; the stretched arm q3 = 0 counts as up): used when it exists inside the joint
   range and is not near singular (σ5 >= ``sigma_dls``) or no more singular than where the
   arm is (moving away from the singular set: this is what lets the arm leave q = 0, the
   stretched start pose, at once);
2. otherwise one damped least-squares step on Pinocchio's Jacobian of the task, with the
   variable damping λ² = λ_max² (1 − (σ5/σ_dls)²) below ``sigma_dls`` (Nakamura &
   Hanafusa 1986; Chiaverini 1997), λ_max = ``lambda_max``; the elbow branch is a bound of
   the step (q3 stays on its side of 0), joint limits hold joints;
3. the slow-down ramp: a step that lowers σ5 while σ5 < ``sigma_slow`` may lower it by at
   most ``approach_rate`` · σ5 · dt (the velocity-damper form σ̇5 >= −γ σ5, first order
   in the step): the nearer the singular set, the slower the approach to it, never reaching
   it; a step that raises σ5 (moving away) is never slowed, so the arm can always leave;
4. the step is scaled (all joints by one factor, so its direction is kept) to at most
   ``speed_scale`` of each joint's velocity limit per cycle: the command is continuous;
5. the command stops moving further than ``max_lead`` = 0.3 rad per joint from the
   configuration the guard last let through (``SlaveState.q_sent``), as BPSC's integrator:
   while the guard holds the arm (the table, a station) the command does not run ahead
   into refused poses; the window never pulls it back (no jump), and 0.3 rad is above the
   smoothed base's lag at full speed (0.2 rad), so it does not bind in free motion.

Thresholds (m/rad, with L = ``angle_length`` = 0.01 m; over the workspace σ5 ≈ 0.002
|sin q3|, the elbow's bend, median of 20000 samples with the tip 0.3 m or more from the
base axis: the 5-D task is singular with the elbow stretched, q3 = 0, the start pose):
``sigma_dls`` = 4e-4 (|q3| ≈ 0.2 rad): there the closed form's joint motion per unit of
weighted task motion reaches 1/σ5 = 2500 rad/m in the worst direction (1 mm asks 2.5 rad,
about 580 cycles of joint 3's budget): the closed-form goal runs away from the arm, so the
damped step takes over; ``lambda_max`` = 4e-4 (λ = lambda_max / L = 0.04 on the angle
rows, whose gain then stays below 1/(2λ) = 12.5 rad per rad of approach or roll), the
damping λ² = λ_max² (1 − (σ5/σ_dls)²) vanishing at ``sigma_dls`` so that the switch is
continuous; ``sigma_slow`` = 8e-4 (|q3| ≈ 0.4 rad): twice ``sigma_dls``, the ramp acts
before the damping does; ``approach_rate`` γ = 2 s⁻¹: σ5 may halve in 0.35 s at the
most, so a pose at q3 = 0.1 is reached from q3 = 0.4 (σ5 a quarter) in 0.7 s or more,
slowing all the way. The position step has its own constant damping
(:data:`strategies.arm_task.POSITION_DAMPING`, regular wherever the tip's own Jacobian
is, i.e. everywhere but the straight arm and the base axis).
"""

from __future__ import annotations

import math
from collections.abc import Mapping
from typing import Any

import numpy as np

from modelctl.config import RobotConfig, load_config
from modelctl.errors import ConfigError
from modelctl.kinematics import omni, schunk
from modelctl.kinematics.stylus import ViewFrame, stylus_direction
from modelctl.model import RobotModel
from modelctl.seams import MasterState, SlaveState
from strategies import params as sp
from strategies.arm_task import SIZE, ArmTask

#: Omni joints read: θ1 … θ6 (position, direction, roll)
MASTER_JOINTS = 6
#: the strategy's own smoothing of its command, per joint (eq. 7.1's form, before the
#: loop's [smoothing]): the shipped [smoothing] passes joint 3 through (α3 = 1: PPC holds
#: it) and smooths joints 2 and 4 with α = 0.05; the Cartesian strategy moves the three
#: pitch joints together, and with joint 3 ahead of the others the tip's path bends (the
#: scripted operator then chases it round its aim: on seed 0, without the lead window,
#: 1 of 3 wires in 265.5 s with joint 3 unsmoothed, 2 of 3 in 191.1 s with it smoothed as
#: 2 and 4 are; 3 of 3 in 105.3 s with the window, 2026-12-25)
DEFAULT_ALPHA = (1.0, 1.0, 0.05, 1.0, 1.0)
#: step of the forward differences of σ5, rad
_H = 1e-7
#: the modes of :attr:`CartesianCommand.mode`
HOLD, CLOSED, DLS = "hold", "closed_form", "dls"


class CartesianCommand:
    """The Cartesian strategy (module docstring)."""

    name = "cartesian"

    def __init__(self, model: RobotModel, task: ArmTask, *, scale: float = 3.0,
                 view: ViewFrame | None = None, pitch_gain: float = 1.0,
                 roll_gain: float = -1.0, sigma_dls: float = 4e-4, lambda_max: float = 4e-4,
                 sigma_slow: float = 8e-4, approach_rate: float = 2.0,
                 speed_scale: float = 0.98, bend: float = 0.6, max_lead: float = 0.3,
                 alpha: tuple[float, ...] = DEFAULT_ALPHA) -> None:
        if model.nv != SIZE:
            raise ValueError(f"the Cartesian strategy drives a {SIZE}-joint arm")
        if not (scale > 0 and sigma_dls > 0 and lambda_max > 0 and sigma_slow >= sigma_dls
                and approach_rate > 0 and 0 < speed_scale <= 1):
            raise ValueError("need scale, sigma_dls, lambda_max, approach_rate > 0, "
                             "sigma_slow >= sigma_dls and 0 < speed_scale <= 1")
        self.task = task
        self.scale = float(scale)
        self.view = view or ViewFrame()
        self.pitch_gain, self.roll_gain = float(pitch_gain), float(roll_gain)
        self.sigma_dls, self.lambda_max = float(sigma_dls), float(lambda_max)
        self.sigma_slow, self.approach_rate = float(sigma_slow), float(approach_rate)
        self.bend = float(bend)
        #: the command stops moving further than this from ``slave.q_sent`` (rad per joint)
        self.max_lead = float(max_lead)
        self._wlo = np.zeros(SIZE)
        self._whi = np.zeros(SIZE)
        self.alpha = np.array(alpha, dtype=float)
        if self.alpha.shape != (SIZE,) or not np.all((self.alpha > 0) & (self.alpha <= 1)):
            raise ValueError(f"alpha must be {SIZE} numbers in (0, 1]")
        self._lower, self._upper = sp.limits(model)
        vmax = np.asarray(model.velocity_limit, dtype=float) * speed_scale
        self._vmax = np.where(np.isfinite(vmax) & (vmax > 0), vmax, np.inf)
        self._out = np.zeros(SIZE)
        self._q = np.zeros(SIZE)          # the last command
        self._step = np.zeros(SIZE)       # this cycle's step: the position's (or all) ...
        self._extra = np.zeros(SIZE)      # ... and the angles' in the position's null space
        self._g = np.zeros(SIZE)
        self._probe = np.zeros(SIZE)
        self._lo = np.zeros(SIZE)         # the step's bounds: joint range and elbow branch
        self._hi = np.zeros(SIZE)
        self._p0 = (0.0, 0.0, 0.0)
        self._P0 = (0.0, 0.0, 0.0)
        self._x0 = (0.0, 0.0, 0.0, 0.0, 0.0)
        #: the angles' reference (stylus pitch, stylus roll, θd, q5), set at the first engage
        self._angles0: tuple[float, float, float, float] | None = None
        self.elbow = "up"
        self.reach = "front"
        self.engaged = False
        #: what the last cycle did: ``hold``, ``closed_form`` or ``dls``
        self.mode = HOLD
        #: σ5 of the last command (m/rad)
        self.sigma = 0.0
        #: the stylus yaw out of the arm's vertical plane the last cycle dropped (rad)
        self.dropped_yaw = 0.0
        #: the slow-down factor of the singularity ramp the last cycle (1: not slowed)
        self.slowdown = 1.0
        #: the run log's columns of this strategy (``strategy_<name>`` in cycles.csv)
        self.log_fields = ("dropped_yaw", "sigma5", "slowdown")
        #: the task target of the last cycle: (p, θd, q5)
        self.target = (0.0, 0.0, 0.0, 0.0, 0.0)
        #: the nearest task to it the arm reaches (the target itself where it can)
        self.reached = self.target

    # -- the stylus ----------------------------------------------------------------------
    def _stylus(self, joints: np.ndarray) -> tuple[tuple[float, float, float], float,
                                                    tuple[float, float, float]]:
        """(P, φ, d): the stylus point and the axis's elevation and direction, arm frame."""
        P = omni.fk(joints[:3])
        d = self.view.apply(stylus_direction(joints))
        phi = math.asin(max(-1.0, min(1.0, -d[2])))
        return (float(P[0]), float(P[1]), float(P[2])), phi, d

    def _target(self, master: MasterState) -> tuple[float, float, float, float, float]:
        P, phi, d = self._stylus(master.joints)
        P0, p0 = self._P0, self._p0
        dv = self.view.apply((P[0] - P0[0], P[1] - P0[1], P[2] - P0[2]))
        k = self.scale
        q1 = float(self._q[0])
        # the stylus's component across the arm's vertical plane is what cannot be followed
        self.dropped_yaw = math.asin(max(-1.0, min(1.0, -math.sin(q1) * d[0]
                                                   + math.cos(q1) * d[1])))
        assert self._angles0 is not None
        phi0, roll0, thd0, q50 = self._angles0
        return (p0[0] + k * dv[0], p0[1] + k * dv[1], p0[2] + k * dv[2],
                thd0 + self.pitch_gain * (phi - phi0),
                q50 + self.roll_gain * (float(master.joints[5]) - roll0))

    # -- the Strategy seam -----------------------------------------------------------------
    def engage(self, master: MasterState, slave: SlaveState) -> None:
        """Capture the stylus and the arm (clutch) and the elbow branch of ``slave.q_sent``."""
        sp.check_engage(master, slave, MASTER_JOINTS, self.name)
        q = slave.q_sent
        self._P0, phi, _ = self._stylus(master.joints)
        self._x0 = self.task.value(q)
        self._p0 = self._x0[:3]
        if self._angles0 is None:
            self._angles0 = (phi, float(master.joints[5]), self._x0[3], self._x0[4])
        self.elbow = "up" if q[2] >= 0.0 else "down"
        self.reach = "front" if self.task.reach(q) >= 0.0 else "back"
        np.copyto(self._q, q)
        np.copyto(self._out, q)
        self.sigma = self.task.measure(q)
        self.target = self.reached = self._x0
        self.engaged = True

    def _bounds(self, slave: SlaveState) -> tuple[np.ndarray, np.ndarray]:
        lo, hi = self._lo, self._hi
        if slave.lower.shape == (SIZE,) and slave.upper.shape == (SIZE,):
            lo[:], hi[:] = slave.lower, slave.upper
        else:
            lo[:], hi[:] = self._lower, self._upper
        if self.elbow == "up":
            lo[2] = max(lo[2], 0.0)
        else:
            hi[2] = min(hi[2], 0.0)
        return lo, hi

    def log_values(self, out: np.ndarray) -> None:
        """The run log's values of :attr:`log_fields` for the last cycle."""
        out[0] = self.dropped_yaw
        out[1] = self.sigma
        out[2] = self.slowdown

    def command(self, master: MasterState, slave: SlaveState, dt: float) -> np.ndarray:
        """The joint command (the same array every call); before :meth:`engage` it holds
        ``slave.q_sent``."""
        if not self.engaged:
            np.copyto(self._out, slave.q_sent)
            self.mode = HOLD
            return self._out
        task, q = self.task, self._q
        lo, hi = self._bounds(slave)
        np.clip(q, lo, hi, out=q)
        x = self.target = self._target(master)
        sigma0 = task.measure(q)
        x = task.within_reach((x[0], x[1], x[2], x[3], min(max(x[4], lo[4]), hi[4])),
                              self.reach, self.bend)
        goal = task.closed_form(x, self.elbow, self.reach, float(q[0]), lo, hi)
        if goal is None:
            goal = task.nearest_in_limits(x, self.elbow, self.reach, float(q[0]), lo, hi)
        self.reached = task.value(goal) if goal is not None else x
        sigma1 = task.measure(goal) if goal is not None else 0.0
        step, extra = self._step, self._extra
        if goal is not None and (sigma1 >= self.sigma_dls or sigma1 >= sigma0):
            self.mode = CLOSED
            np.subtract(goal, q, out=step)
            extra[:] = 0.0
        else:
            self.mode = DLS
            ratio = sigma0 / self.sigma_dls
            lam = self.lambda_max / task.length
            lam2 = lam * lam * (1.0 - ratio * ratio) if ratio < 1.0 else 0.0
            if goal is not None:
                x = task.value(goal)        # a task the arm reaches inside its limits
            task.dls_step(q, x, lam2, lo, hi, step, extra)
        self._ramp(q, sigma0, dt, step, extra)
        budget = self._vmax * dt
        _fit(step, extra, budget)
        if math.isfinite(self.max_lead):
            # the window of what the guard let through: the command stops running further
            # ahead, it is never pulled back (no jump)
            wlo, whi = self._wlo, self._whi
            np.subtract(slave.q_sent, self.max_lead, out=wlo)
            np.minimum(wlo, q, out=wlo)
            np.add(slave.q_sent, self.max_lead, out=whi)
            np.maximum(whi, q, out=whi)
            q += step
            q += extra
            np.clip(q, wlo, whi, out=q)
        else:
            q += step
            q += extra
        np.clip(q, lo, hi, out=q)
        self.sigma = task.measure(q)
        out = self._out                          # the pitch joints' lag evened out
        out += self.alpha * (q - out)
        return out

    def _ramp(self, q: np.ndarray, sigma0: float, dt: float, step: np.ndarray,
              extra: np.ndarray) -> None:
        """The slow-down ramp near the singular set: the step may lower σ5 by at most
        γ σ5 dt (first order, along the gradient g of σ5); only its component along g is
        cut, a step that raises σ5 is left alone. The closed form's step is cut along g;
        of a least-squares step only the angles' part is (along N g, inside the null space
        of the tip: the tip's own step is regular at the 5-D singular set, q3 = 0, and is
        not slowed by it)."""
        self.slowdown = 1.0
        if not sigma0 < self.sigma_slow:
            return
        g = self._gradient(q, sigma0)
        if self.mode == DLS:
            g = self.task.null @ g
            moving = extra
        else:
            moving = step
        gg = float(g @ g)
        if gg <= 0.0:
            return
        total = float(g @ moving)
        allowed = self.approach_rate * sigma0 * dt
        if total >= -allowed:
            return
        self.slowdown = allowed / -total
        moving += ((-allowed - total) / gg) * g      # put back along g what was too much

    def _gradient(self, q: np.ndarray, sigma0: float) -> np.ndarray:
        """∇σ5 at ``q`` by forward differences (σ5 is cheap: closed form)."""
        g, probe = self._g, self._probe
        np.copyto(probe, q)
        for k in range(SIZE):
            probe[k] += _H
            g[k] = (self.task.measure(probe) - sigma0) / _H
            probe[k] = q[k]
        return g


def _fit(step: np.ndarray, extra: np.ndarray, budget: np.ndarray) -> None:
    """Keep |step + extra| within ``budget`` per joint: ``step`` (the position's, or the
    closed form's) scaled by one factor first (its direction kept), then as much of
    ``extra`` (the angles' step in the position's null space) as still fits."""
    worst = float(np.max(np.abs(step) / budget))
    if worst > 1.0:
        step /= worst
    s = 1.0
    for a, c, b in zip(step.tolist(), extra.tolist(), budget.tolist(), strict=True):
        if c > 0.0 and a + c > b:
            s = min(s, (b - a) / c)
        elif c < 0.0 and a + c < -b:
            s = min(s, (b + a) / -c)
    extra *= max(s, 0.0)


def _dh(config: RobotConfig, where: str, section: str) -> schunk.SchunkDH:
    analytic = config.analytic
    if analytic is None or analytic.kind != "schunk-dh":
        raise ConfigError(f"{where}: [{section}] needs the closed form of the Schunk arm "
                          f"([analytic] kind = \"schunk-dh\" in {config.path or 'the .toml'} "
                          "beside the URDF); use a strategy written for this arm")
    return schunk.SchunkDH(**analytic.params)


def create(model: RobotModel, params: Mapping[str, Any], where: str) -> CartesianCommand:
    """Cartesian: the stylus point drives the cutter tip, its pitch and roll the tool's."""
    t = sp.table("cartesian", params, where)
    section = t.section
    if model.nv != SIZE:
        raise ConfigError(f"{t.path}: [{section}] drives a {SIZE}-joint arm (position, "
                          f"approach, roll); '{model.name}' has {model.nv} joints")
    config = load_config(model.urdf.path)
    frame = config.model.cutter_frame or config.model.tool_frame
    if frame is None:
        raise ConfigError(f"{t.path}: [{section}] needs the cutter frame ([model] "
                          "cutter_frame in the .toml beside the URDF)")
    dh = _dh(config, str(t.path), section)
    length = t.number_or("angle_length", 0.01, positive=True)
    yaw = t.number_or("view_yaw", 0.0)
    pitch = t.number_or("view_pitch", 0.0)
    if not abs(pitch) < math.pi / 2:
        raise ConfigError(f"{t.path}: [{section}] view_pitch = {pitch} must lie within "
                          "±1.5707 rad (how far the view looks down)")
    kw = {key: t.number_or(key, default, positive=True) for key, default in (
        ("scale", 3.0), ("sigma_dls", 4e-4), ("lambda_max", 4e-4), ("sigma_slow", 8e-4),
        ("approach_rate", 2.0), ("speed_scale", 0.98))}
    kw["bend"] = t.number_or("bend", 0.6, minimum=0.0)
    kw["max_lead"] = t.number_or("max_lead", 0.3, positive=True)
    if not kw["bend"] < 1.5:
        raise ConfigError(f"{t.path}: [{section}] bend = {kw['bend']} must be below 1.5 rad "
                          "(how far the elbow stays bent when the approach gives way)")
    if kw["sigma_slow"] < kw["sigma_dls"]:
        raise ConfigError(f"{t.path}: [{section}] sigma_slow = {kw['sigma_slow']} must be at "
                          f"least sigma_dls = {kw['sigma_dls']} (the ramp starts first)")
    if kw["speed_scale"] > 1.0:
        raise ConfigError(f"{t.path}: [{section}] speed_scale = {kw['speed_scale']} must be "
                          "at most 1 (a fraction of the URDF's velocity limits)")
    alpha = t.vector("alpha", SIZE)
    if alpha is not None and not all(0.0 < a <= 1.0 for a in alpha):
        raise ConfigError(f"{t.path}: [{section}] alpha = {list(alpha)}: every alpha must "
                          "lie in (0, 1] (1: not smoothed)")
    pitch_gain = t.number_or("pitch_gain", 1.0)
    roll_gain = t.number_or("roll_gain", -1.0)
    t.done()
    try:
        task = ArmTask(model, dh, frame, length)
    except Exception as exc:        # the frame is not in the URDF
        raise ConfigError(f"{t.path}: [{section}] {exc}") from None
    return CartesianCommand(model, task, view=ViewFrame(yaw, pitch), pitch_gain=pitch_gain,
                            roll_gain=roll_gain, alpha=DEFAULT_ALPHA if alpha is None
                            else tuple(alpha), **kw)
