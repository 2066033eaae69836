"""The safety guard: every command passes it, nothing unchecked leaves it.

``guard.filter(q_prev, q_cmd, dt)`` takes the previous safe configuration, the commanded
one and the cycle time, and returns the configuration to send and a :class:`Verdict`:

- bad input (NaN, infinite, wrong size, non-positive dt): q_prev is held;
- a command that satisfies every rule (checked exactly: FK, spheres, table, limits,
  velocity) is sent as is;
- otherwise, without the QP layer, q_prev is held and the verdict names the rule (and
  for self-collision the sphere pair); with it (:mod:`.projection`), the command is first
  clipped into the exact box of the box rules (velocity, joint limits): if the clipped
  command passes every rule exactly it is sent (it is then the closest safe
  configuration). Else the clipped command is projected onto the rules linearised
  around q_prev and the result is checked exactly again; if it fails, the step is halved
  (up to :data:`BACKTRACK` times, each checked exactly), since from a safe q_prev a short
  enough step along a first-order safe direction is safe. If nothing passes, or the
  solver fails, q_prev is held and the verdict says why. From a safe q_prev the QP is
  always feasible (dq = 0 satisfies it), so ``held_infeasible`` then means the solver
  failed, and its detail says so.

With ``[damper] enabled`` a velocity damper (:mod:`.rules.damper`) is the last rule: it
limits how fast the obstacle distances may shrink near an obstacle. With the QP layer its
rows enter the QP like any rule's; without it, a command that fails a rule (the damper or
an obstacle it would have run into) is scaled toward q_prev by the fraction the damper
allows (each distance taken as linear along the step) and checked exactly again, halving
the fraction up to :data:`BACKTRACK` times; the verdict is then ``projected`` with a
detail that says so, else q_prev is held as without the damper. Without the damper
nothing of this runs.

The guard is built once from a model and its configuration; each call allocates nothing
it can reuse (the returned array and the verdict are overwritten by the next call).
"""

from __future__ import annotations

import math
from collections.abc import Sequence

import numpy as np

from modelctl.config import RobotConfig
from modelctl.errors import ConfigError, InputError
from modelctl.model import RobotModel
from modelctl.safety import kernels
from modelctl.safety.projection import Projection
from modelctl.safety.rules import (
    ExactPairs,
    JointLimits,
    Rule,
    SelfCollision,
    TableTop,
    VelocityLimits,
)
from modelctl.safety.rules.damper import VelocityDamper
from modelctl.safety.settings import GuardSettings, SafetySettings
from modelctl.safety.spheres import SphereModel
from modelctl.safety.state import SafetyState
from modelctl.safety.verdict import Status, Verdict

_NUMBER = (int, float)

#: how many times a projected step that fails the exact check is halved and checked again
BACKTRACK = 5


class SafetyGuard:
    def __init__(self, model: RobotModel, rules: Sequence[Rule],
                 spheres: SphereModel | None = None, point_frames: tuple[int, ...] = (),
                 guard: GuardSettings | None = None) -> None:
        self.model = model
        self.rules = tuple(rules)
        self.spheres = spheres
        self.settings = guard or GuardSettings()
        self.state = SafetyState(model, spheres, point_frames)        # the candidate
        self.prev = SafetyState(model, spheres, point_frames)         # the QP's base point
        self._prev_valid = False
        #: every rule accepts the QP's base configuration ``prev``
        self._prev_safe = False
        self._prev_margins = np.zeros(len(self.rules))
        self._candidate = np.zeros(model.nv)
        self._dq = np.zeros(model.nv)
        self.verdict = Verdict(tuple(r.name for r in self.rules))
        self.out = np.zeros(model.nv)
        self.projection = (Projection(model.nv, self.rules, self.settings, model.joint_names)
                           if self.settings.qp else None)
        #: the velocity damper, if one of the rules is (the QP-less path scales for it)
        self.damper = next((r for r in self.rules if isinstance(r, VelocityDamper)), None)

    @classmethod
    def from_config(cls, model: RobotModel, config: RobotConfig, qp: bool | None = None,
                    solver: str | None = None, extra_rules: Sequence[Rule] = (),
                    damper: bool | None = None) -> SafetyGuard:
        """The guard of the configuration beside the URDF (``qp``/``solver``/``damper``
        override it; ``damper``: the ``[damper]`` rule on or off).

        ``extra_rules`` (e.g. one per wire station of a scene) come after the built-in
        rules, are checked exactly like them and enter the QP with their rows and boxes.
        A rule that reads world points uses ``state.table_points`` (the ``[table] points``
        frames) or its own kinematics.
        """
        safety: SafetySettings = config.safety or SafetySettings()
        where = config.path or model.urdf.path
        spheres = (SphereModel.from_settings(model, safety.self_collision, config.path)
                   if safety.self_collision else None)
        try:
            rules: list[Rule] = [JointLimits(model, safety.limits.margin),
                                 VelocityLimits(model, safety.limits.velocity_scale)]
        except ValueError as exc:
            raise ConfigError(f"{where}: {exc}") from None
        points: tuple[int, ...] = ()
        if safety.table is not None:
            names = safety.table.points
            points = tuple(model.frame_id(n) for n in names)
            rules.append(TableTop(safety.table.z_min, spheres, names))
        if spheres is not None:
            rules.append(SelfCollision(spheres, safety.guard.pairs_in_qp))
        sc = safety.self_collision
        if sc is not None and sc.exact:           # only then: the Schunk guard is untouched
            rules.append(ExactPairs.from_settings(model, sc, where=str(where)))
        rules.extend(extra_rules)
        ds = safety.damper
        if ds.enabled if damper is None else damper:
            obstacles = [r for r in rules if not isinstance(r, JointLimits | VelocityLimits)]
            rules.append(VelocityDamper(model, spheres, points, obstacles, gain=ds.gain,
                                        influence=ds.influence, security=ds.security,
                                        rows=ds.rows))
        settings = safety.guard
        if qp is not None or solver is not None:
            settings = GuardSettings(qp=settings.qp if qp is None else qp,
                                     solver=solver or settings.solver,
                                     weights=settings.weights, tighten=settings.tighten,
                                     pairs_in_qp=settings.pairs_in_qp,
                                     tolerance=settings.tolerance)
        return cls(model, rules, spheres, points, settings)

    # -- checks -----------------------------------------------------------------------
    def _margins(self, state: SafetyState, margins: np.ndarray) -> int:
        """Fill every rule's margin; return the index of the first violated rule, or -1."""
        first = -1
        for k, rule in enumerate(self.rules):
            m = rule.margin(state)
            margins[k] = m
            if first < 0 and not m >= 0.0:
                first = k
        return first

    def _decide(self, state: SafetyState, k: int, status: Status | None = None) -> None:
        rule = self.rules[k]
        v = self.verdict
        v.status = status or rule.status
        v.rule, v.detail, v.pair = rule.name, rule.detail(state), rule.pair(state)

    def check(self, q_prev: np.ndarray, q: np.ndarray, dt: float) -> Verdict:
        """The verdict on ``q`` reached from ``q_prev`` in ``dt``, never projected.

        ACCEPTED means ``q`` itself satisfies every rule; nothing is remembered.
        """
        self._filter(q_prev, q, dt, project=False)
        return self.verdict

    def warm_up(self, q: np.ndarray, dt: float) -> None:
        """Run every per-cycle path once at ``q``: the exact check, and with the QP layer
        the box, the rows' Jacobians and one solve, so that compilation and the solver's
        first call happen before the first deadline, never on it. Remembers nothing."""
        self.check(q, q, dt)
        if self.damper is not None:               # its step scaling (the QP-less path)
            self.damper.scale(self.state)
        proj = self.projection
        if proj is not None:
            prev = self._prev_state(q, dt)
            # a command one velocity step away on every joint: it is clipped and projected
            step = np.where(np.isfinite(self.model.velocity_limit),
                            np.asarray(self.model.velocity_limit) * dt * 2.0, 0.01)
            cmd = np.clip(q + step, self.model.lower, self.model.upper)
            if proj.prepare(prev, cmd):
                proj.solve(prev, self._prev_safe)
        self._prev_valid = False
        self._prev_safe = False
        self.verdict.reset()

    def filter(self, q_prev: np.ndarray, q_cmd: object, dt: float
               ) -> tuple[np.ndarray, Verdict]:
        """The configuration to send for ``q_cmd`` and the verdict (see module docstring)."""
        return self._filter(q_prev, q_cmd, dt, project=True)

    def _filter(self, q_prev: np.ndarray, q_cmd: object, dt: float, project: bool
                ) -> tuple[np.ndarray, Verdict]:
        nv = self.model.nv
        q_prev = np.asarray(q_prev, dtype=float)
        if q_prev.shape != (nv,) or not kernels.all_finite(q_prev):
            raise InputError(f"the previous safe configuration must be {nv} finite joint "
                             f"values, got {q_prev.tolist()}")
        v = self.verdict
        v.reset()
        self.out[:] = q_prev
        try:
            cmd = np.asarray(q_cmd, dtype=float)
        except (TypeError, ValueError):
            cmd = None
        if not (isinstance(dt, _NUMBER) and math.isfinite(dt) and dt > 0):
            v.status, v.detail = Status.HELD_BAD_INPUT, f"cycle time dt = {dt!r} s"
            return self.out, v
        if cmd is None or cmd.shape != (nv,):
            shape = "not numbers" if cmd is None else f"shape {cmd.shape}"
            v.status, v.detail = Status.HELD_BAD_INPUT, f"command is {shape}, needs ({nv},)"
            return self.out, v
        if not kernels.all_finite(cmd):
            v.status, v.detail = Status.HELD_BAD_INPUT, "command has NaN or infinite values"
            return self.out, v

        first = self._margins(self.state.evaluate(cmd, q_prev, dt), v.margins)
        if first < 0:
            v.status = Status.ACCEPTED
            self.out[:] = cmd
            if project:
                self._remember(self.state)
            return self.out, v
        if self.projection is None or not project:
            if project and self.damper is not None:
                return self._scaled(q_prev, cmd, dt, first)
            self._decide(self.state, first)
            return self.out, v

        prev = self._prev_state(q_prev, dt)
        proj = self.projection
        if not proj.prepare(prev, cmd):
            self._decide(self.state, first, Status.HELD_INFEASIBLE)
            v.detail = f"{proj.failure} (command: {v.detail})"
            return self.out, v
        if proj.clipped:              # the clipped command may already be safe: send it
            first = self._margins(self.state.evaluate(proj.target, q_prev, dt), v.margins)
            if first < 0:
                return self._projected(proj.target)
        dq = proj.solve(prev, self._prev_safe)
        if dq is None:
            self._decide(self.state, first, Status.HELD_INFEASIBLE)
            v.detail = f"{proj.failure} (command: {v.detail})"
            return self.out, v
        self._dq[:] = dq
        candidate = self._candidate
        for _ in range(BACKTRACK + 1):
            np.add(q_prev, self._dq, out=candidate)
            first = self._margins(self.state.evaluate(candidate, q_prev, dt), v.margins)
            if first < 0:
                return self._projected(candidate)
            if not self._prev_safe:
                break                 # shorter steps cannot mend an unsafe start
            self._dq *= 0.5
        self._decide(self.state, first, Status.HELD_UNSAFE_SOLUTION)
        return self.out, v

    def _scaled(self, q_prev: np.ndarray, cmd: np.ndarray, dt: float, first: int
                ) -> tuple[np.ndarray, Verdict]:
        """Without the QP: the step to ``cmd`` (refused by rule ``first``, evaluated in
        ``self.state``) shortened to what the damper allows, checked exactly."""
        assert self.damper is not None
        v = self.verdict
        s = self.damper.scale(self.state)
        candidate, step = self._candidate, self._dq
        np.subtract(cmd, q_prev, out=step)
        for _ in range(BACKTRACK + 1):
            if s <= 0.0:
                break
            np.multiply(step, s, out=candidate)
            candidate += q_prev
            if self._margins(self.state.evaluate(candidate, q_prev, dt), v.margins) < 0:
                self._projected(candidate)
                v.rule, v.detail = self.damper.name, f"step scaled to {s:.3f} by the damper"
                return self.out, v
            s *= 0.5
        self._margins(self.state.evaluate(cmd, q_prev, dt), v.margins)
        self._decide(self.state, first)
        return self.out, v

    def _projected(self, q: np.ndarray) -> tuple[np.ndarray, Verdict]:
        """Send ``q`` (just checked exactly in ``self.state``) as the projected command."""
        self.verdict.status = Status.PROJECTED
        self.out[:] = q
        self._remember(self.state)
        return self.out, self.verdict

    # -- the QP's linearisation point -----------------------------------------------------
    def _remember(self, state: SafetyState) -> None:
        """Keep the state just sent: it is the next cycle's q_prev."""
        if self.projection is None:
            return
        self.prev, self.state = state, self.prev
        self._prev_valid = True
        self._prev_safe = True        # it passed every rule

    def _prev_state(self, q_prev: np.ndarray, dt: float) -> SafetyState:
        if not (self._prev_valid and kernels.same(self.prev.q, q_prev)):
            self.prev.evaluate(q_prev, q_prev, dt)
            self._prev_valid = True
            self._prev_safe = self._margins(self.prev, self._prev_margins) < 0
        self.prev.q_prev[:] = q_prev
        self.prev.dt = dt
        return self.prev
