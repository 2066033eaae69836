"""A velocity damper: the guard slows the arm down before an obstacle instead of stopping it.

For every obstacle distance d the other rules keep (each row of the table rule: a sphere
or a table point above the table; every checked sphere pair of the self-collision rule;
each row of a station rule; any rule with rows), within the influence distance d_i:

    ḋ >= −γ (d − d_s)                                                (velocity form)

γ in s⁻¹, d_s the security distance. Over one cycle of dt seconds from q_prev to q:

    d(q) − d(q_prev) >= −γ dt max(d(q_prev) − d_s, 0)                 (step form)

so d decays at most exponentially toward d_s and never reaches it from above; a motion
that leaves d as it is or makes it grow is never limited (the bound is never positive),
and dq = 0 always passes. Only the approach component is limited: the QP row of a
distance is −∇d · dq <= γ dt max(d − d_s, 0), which leaves every direction along the
boundary free; the arm slides along an obstacle and slows as it nears one. Both forms are
the same bound (the step form is the velocity form times dt: an allowed approach speed,
whatever the cycle time; ``tests/modelctl/safety/test_damper.py`` checks it, since a
peer's collision limit divides the gain by dt where it should multiply).

As every rule: :meth:`VelocityDamper.margin` judges the step exactly (the distances at q
and at q_prev from the forward kinematics, no linearisation), :meth:`~VelocityDamper.linearize`
gives the QP its ``rows`` most constraining distances, and with the QP off the guard
scales the step down until the damper accepts it (:mod:`modelctl.safety.guard`).

Values (``[damper]`` beside the URDF, :mod:`modelctl.safety.settings`): γ = 10 s⁻¹ as in
OSCBF (Pink's barriers default to γ = 1 s⁻¹, Robotics Toolbox's velocity damper uses an
influence distance of 0.3 m and a stopping distance of 0.05 m). The distances here are
margins, already net of each rule's own safety distance (table margin, sphere buffer,
station margin), so d_s = 0: the damper slows the approach to the boundary the rule
enforces. d_i = 0.05 m: at γ = 10 s⁻¹ the allowed approach speed there is 0.5 m/s, above
anything the arm does (its tip moves at most about 0.4 m/s at the URDF's velocity limits),
so entering the influence zone changes nothing at once; 1 cm from a boundary the approach
is held to 0.1 m/s, 1 mm from it to 1 cm/s.
"""

from __future__ import annotations

import math
from collections.abc import Sequence

import numpy as np
from numba import njit

from modelctl.model import RobotModel
from modelctl.safety import kernels
from modelctl.safety.rules.base import Rule
from modelctl.safety.rules.self_collision import SelfCollision
from modelctl.safety.rules.table import TableTop
from modelctl.safety.spheres import SphereModel
from modelctl.safety.state import SafetyState
from modelctl.safety.verdict import Status

#: the rhs of a QP row no distance fills (0 · dq <= this)
_SLACK = 1.0


@njit(cache=True, nogil=True)
def _worst_slack(d, start, security, gain_dt, influence):  # pragma: no cover - compiled
    """(min, argmin) over the distances within ``influence`` at ``start`` of
    d − start + gain_dt · max(start − security, 0); (inf, -1) when none is near."""
    best, at = np.inf, -1
    for k in range(d.shape[0]):
        s0 = start[k]
        if s0 < influence:
            room = s0 - security
            v = d[k] - s0 + gain_dt * (room if room > 0.0 else 0.0)
            if v < best:
                best, at = v, k
    return best, at


@njit(cache=True, nogil=True)
def _step_fraction(d, start, security, gain_dt, influence):  # pragma: no cover - compiled
    """min(1, min over the shrinking distances within ``influence`` at ``start`` of
    allowed / shrink), at least 0."""
    best = 1.0
    for k in range(d.shape[0]):
        s0 = start[k]
        shrink = s0 - d[k]
        if s0 < influence and shrink > 0.0:
            room = s0 - security
            f = gain_dt * (room if room > 0.0 else 0.0) / shrink
            if f < best:
                best = f
    return best if best > 0.0 else 0.0


class _Distances:
    """The per-row distances of one rule: values at a state, and −∇d of chosen rows."""

    size = 0

    def values(self, state: SafetyState, out: np.ndarray) -> None:
        raise NotImplementedError

    def rows(self, state: SafetyState, index: np.ndarray) -> np.ndarray:
        """−∇d (len(index), nv) of the rows ``index`` at ``state``."""
        raise NotImplementedError


class _TableDistances(_Distances):
    """Each moving sphere's and table point's height margin (the table rule's rows)."""

    def __init__(self, rule: TableTop) -> None:
        self.rule = rule
        self.size = rule.rows

    def values(self, state: SafetyState, out: np.ndarray) -> None:
        kernels.height_margins(state.points, self.rule.first, self.rule.lift, out)

    def rows(self, state: SafetyState, index: np.ndarray) -> np.ndarray:
        state.ensure_jacobians()
        return -state.point_jacobians[self.rule.first + index, 2, :]


class _PairDistances(_Distances):
    """Every checked sphere pair's margin (all of them, not only the QP's closest)."""

    def __init__(self, rule: SelfCollision) -> None:
        self.size = len(rule.spheres.pair_i)

    def values(self, state: SafetyState, out: np.ndarray) -> None:
        out[:] = state.pair_margins

    def rows(self, state: SafetyState, index: np.ndarray) -> np.ndarray:
        state.ensure_jacobians()
        table = state.pair_table
        i, j = table[index, 0].astype(int), table[index, 1].astype(int)
        diff = state.pair_differences[index]
        dist = np.linalg.norm(diff, axis=1, keepdims=True)
        n = np.divide(diff, dist, out=np.zeros_like(diff), where=dist > 1e-12)
        J = state.sphere_jacobians
        return -np.einsum("rk,rkv->rv", n, J[i] - J[j])


class _RuleDistances(_Distances):
    """Any rule's rows through the Rule seam: ``linearize`` with no tightening writes each
    row's margin into h and −∇ of it into G (a station rule's, the exact pairs')."""

    def __init__(self, rule: Rule, nv: int) -> None:
        self.rule = rule
        self.size = rule.rows
        self._G = np.zeros((rule.rows, nv))
        self._h = np.zeros(rule.rows)

    def values(self, state: SafetyState, out: np.ndarray) -> None:
        self.rule.linearize(state, self._G, out, 0.0)

    def rows(self, state: SafetyState, index: np.ndarray) -> np.ndarray:
        self.rule.linearize(state, self._G, self._h, 0.0)
        return self._G[index]


def _distances(rule: Rule, nv: int) -> _Distances:
    if isinstance(rule, TableTop):
        return _TableDistances(rule)
    if isinstance(rule, SelfCollision):
        return _PairDistances(rule)
    return _RuleDistances(rule, nv)


class VelocityDamper(Rule):
    """ḋ >= −γ (d − d_s) for every distance of ``sources`` within ``influence`` (module
    docstring); ``gain`` γ in s⁻¹, ``influence`` d_i and ``security`` d_s in m."""

    name = "damper"
    status = Status.REJECTED_RULE

    def __init__(self, model: RobotModel, spheres: SphereModel | None,
                 point_frames: tuple[int, ...], sources: Sequence[Rule], gain: float = 10.0,
                 influence: float = 0.05, security: float = 0.0, rows: int = 8) -> None:
        if not (gain > 0 and math.isfinite(gain) and 0.0 <= security < influence):
            raise ValueError("the damper needs gain > 0 and 0 <= security < influence")
        self.gain, self.influence, self.security = float(gain), float(influence), float(security)
        self.sources = tuple(s for s in sources if s.rows or isinstance(s, SelfCollision))
        self._parts = [_distances(s, model.nv) for s in self.sources]
        self._names = [s.name for s in self.sources]
        self.size = sum(p.size for p in self._parts)
        self.rows = min(rows, self.size)
        self._offsets = np.cumsum([0] + [p.size for p in self._parts])
        self._spans = [(p, int(a), int(b)) for p, a, b in
                       zip(self._parts, self._offsets[:-1], self._offsets[1:], strict=True)]
        #: the distances where the step starts, evaluated here (q_prev)
        self._prev = SafetyState(model, spheres, point_frames)
        self._prev_q = np.full(model.nv, np.nan)
        self._prev_dt = -1.0
        self._d_prev = np.zeros(self.size)
        self._d = np.zeros(self.size)
        self._worst = -1

    # -- the distances -------------------------------------------------------------------
    def distances(self, state: SafetyState, out: np.ndarray | None = None) -> np.ndarray:
        """Every distance at ``state.q`` (m), sources in order."""
        out = self._d if out is None else out
        for part, a, b in self._spans:
            part.values(state, out[a:b])
        return out

    def _start(self, state: SafetyState) -> np.ndarray:
        """The distances at ``state.q_prev``, evaluated once per q_prev."""
        if self._prev_dt != state.dt or not kernels.same(self._prev_q, state.q_prev):
            self._prev.evaluate(state.q_prev, state.q_prev, state.dt)
            self.distances(self._prev, self._d_prev)
            self._prev_q[:] = state.q_prev
            self._prev_dt = state.dt
        return self._d_prev

    def allowed(self, d: np.ndarray, dt: float) -> np.ndarray:
        """How much each distance may shrink in a step of ``dt`` from distances ``d``:
        γ dt max(d − d_s, 0) within the influence distance, inf outside it."""
        out = np.maximum(d - self.security, 0.0) * (self.gain * dt)
        out[~(d < self.influence)] = np.inf
        return out

    def speed_bounds(self, d: np.ndarray) -> np.ndarray:
        """The velocity form: the fastest each distance may shrink, γ max(d − d_s, 0) m/s
        within the influence distance (inf outside)."""
        out = np.maximum(d - self.security, 0.0) * self.gain
        out[~(d < self.influence)] = np.inf
        return out

    # -- the Rule seam ---------------------------------------------------------------------
    def margin(self, state: SafetyState) -> float:
        """min over the distances within the influence distance at q_prev of
        d(q) − d(q_prev) + γ dt max(d(q_prev) − d_s, 0), m (inf: none near)."""
        start = self._start(state)
        d = self.distances(state)
        value, k = _worst_slack(d, start, self.security, self.gain * state.dt,
                                self.influence)
        self._worst = int(k)
        return float(value)

    def _part(self, k: int) -> tuple[str, int]:
        s = int(np.searchsorted(self._offsets, k, side="right") - 1)
        return self._names[s], k - int(self._offsets[s])

    def detail(self, state: SafetyState) -> str:
        self.margin(state)
        k = self._worst
        if k < 0:
            return f"no distance within {self.influence:g} m"
        start, d = self._d_prev[k], self._d[k]
        name, row = self._part(k)
        limit = self.allowed(self._d_prev[k: k + 1], state.dt)[0]
        return (f"{name} row {row}: {start:.4f} m -> {d:.4f} m in {state.dt:.4f} s, may "
                f"shrink by {limit:.4f} m (gain {self.gain:g}/s)")

    def scale(self, state: SafetyState) -> float:
        """The fraction of the step from ``state.q_prev`` to ``state.q`` that each
        distance's bound allows, taking each distance as linear along the step (the guard
        checks the scaled step exactly): min over the shrinking distances near an obstacle
        of allowed / shrink, at most 1."""
        start = self._start(state)
        d = self.distances(state)
        return float(_step_fraction(d, start, self.security, self.gain * state.dt,
                                    self.influence))

    def linearize(self, state: SafetyState, G: np.ndarray, h: np.ndarray, tighten: float
                  ) -> None:
        """The ``rows`` nearest distances within the influence distance at ``state.q`` (the
        QP's base, q_prev): −∇d · dq <= γ dt max(d − d_s, 0) − tighten; rows left over are
        0 · dq <= 1."""
        G[:] = 0.0
        h[:] = _SLACK
        d = self.distances(state)
        near = np.flatnonzero(d < self.influence)
        if not len(near) or not self.rows:
            return
        chosen = near[np.argsort(d[near], kind="stable")[: self.rows]]
        h[: len(chosen)] = self.allowed(d[chosen], state.dt) - tighten
        for part, a, b in zip(self._parts, self._offsets[:-1], self._offsets[1:], strict=True):
            at = np.flatnonzero((chosen >= a) & (chosen < b))
            if len(at):
                G[at] = part.rows(state, chosen[at] - a)
