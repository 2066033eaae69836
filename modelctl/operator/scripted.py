"""The scripted operator: performs the wire-cutting task of thesis §9.1 through the master.

It behaves as a person would who has had a demonstration but knows nothing of the command
strategy: it looks at where the cutter tip is (with a reaction delay), moves the stylus
with bounded speed and a little tremor, aims with an error, holds the white button
(deadman) while moving, re-centres the stylus by releasing it (clutching) when the stylus
runs out of range, and presses the blue button to cut. It learns how the cutter answers
the stylus (:mod:`modelctl.operator.estimator`), first from a few familiarisation probes,
then continuously, so it works with every strategy, including ones it has never seen:
position-position, position-speed, or a mix.

It drives the master (a simulated Omni, the *hand*), never the arm: the loop reads it as
its :class:`~modelctl.seams.Master`, and tells it what the operator sees through
:meth:`ScriptedOperator.observe` after every cycle.

Cost: :meth:`~ScriptedOperator.observe` runs every cycle, so it works on plain floats
(the three armature joints, the seen tip, the aim: tuples, unrolled) and calls numpy only
where the computation is a reduction (norms, dot products, the 3×3 solve: BLAS and LAPACK,
whose rounding plain floats do not reproduce), on the same values in the same layout as
an array-based computation would. Element-wise float arithmetic is the same IEEE
arithmetic as numpy's, so a seed gives the same session, cycle for cycle. A cycle looks
up the seen tip once; what depends only on the station (the middle of its red wire) or on
the learnt model (the damped least-squares matrix) is built once; the person's random
draws come from their generator in blocks (the same stream as one call per draw).
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from typing import Any, Protocol

import numpy as np

from modelctl.kinematics.stylus import stylus_direction
from modelctl.operator.cartesian_hand import CartesianHand, fit_cartesian, point
from modelctl.operator.estimator import ResponseModel
from modelctl.operator.history import Follower, TimedRing
from modelctl.operator.skill import OperatorSkill
from modelctl.scene.task import TaskState
from modelctl.seams import CUT, DEADMAN, MasterState

#: three floats: armature joints (θ1, θ2, θ3 − θ2) or a point in the arm's base frame
Vec = tuple[float, float, float]


class Hand(Protocol):
    """What the operator holds: a simulated master it can set (a simulated Omni, whose
    ``ranges.bounds()`` are those of θ1, θ2, the relative elbow θ3 − θ2, θ4 … θ6). A hand
    with ``set_armature(θ1, θ2, θ3)`` (three floats, the gimbal kept) is posed by it after
    the first :meth:`set_joints`: the cheap setter of
    :class:`~hardware.masters.sim_omni.SimOmni`."""

    n_joints: int
    ranges: Any

    def set_joints(self, theta: np.ndarray) -> Any: ...

    def set_buttons(self, buttons: int) -> None: ...

    def read(self) -> MasterState: ...

    def close(self) -> None: ...


#: armature joints the operator moves: θ1, θ2 and the relative elbow θ3 − θ2 of the Omni
#: (the hand's natural coordinates: each has its own mechanical stop); the gimbal is held
_ARM = 3
#: the assumed lag between a stylus motion and the cutter answering it (smoothing,
#: tracking), s; the learning pairs what it sees with what it did this long before
_LAG = 0.3
#: horizon of the speed part of the response model, s
_HORIZON = 0.5
#: length of one learning window, s
_WINDOW = 0.4
#: the stylus keeps this far from its stops (rad) or the operator clutches
_MARGIN = 0.04
#: standard normals taken from the person's generator at a time
_NORMALS = 384


def _clip(x: float, lo: float, hi: float) -> float:
    """``np.clip`` of one float (NaN stays NaN)."""
    return lo if x < lo else (hi if x > hi else x)


def _sign(x: float) -> float:
    """``np.sign`` of one float, as far as comparing signs goes (±0 and NaN as they are)."""
    return 1.0 if x > 0.0 else (-1.0 if x < 0.0 else x)


def _norm(x: np.ndarray) -> float:
    """``float(np.linalg.norm(x))`` of a contiguous float64 vector: the same dot product,
    the same correctly rounded square root."""
    return math.sqrt(x.dot(x))


class ScriptedOperator:
    """A simulated person at the master. ``hand``: the simulated master device; ``clock``:
    the loop's clock; ``task``: the session's progress (the operator sees the stations,
    their wires and which are cut); ``seed``: the person's randomness (aim, tremor)."""

    def __init__(self, hand: Hand, clock: Any, task: TaskState,
                 skill: OperatorSkill | None = None, seed: int = 0) -> None:
        self.hand = hand
        self.clock = clock
        self.task = task
        self.skill = skill or OperatorSkill()
        self.rng = np.random.default_rng(seed)
        self._normals: list[float] = []
        self._normal_at = 0
        self.n_joints = hand.n_joints
        first = hand.read()
        self.home = first.joints.copy()
        self._pose = first.joints.copy()
        self._set_armature = getattr(hand, "set_armature", None)
        self._posed = False
        self._hand_buttons: int | None = None
        # the hand's intended armature joints (θ1, θ2, θ3 − θ2)
        j = first.joints
        self.s: Vec = (float(j[0]), float(j[1]), float(j[2] - j[1]))
        self.home_s = self.s
        self.s_engage = self.s
        lower, upper = hand.ranges.bounds()
        lo = np.asarray(lower, dtype=float)[:_ARM].tolist()
        up = np.asarray(upper, dtype=float)[:_ARM].tolist()
        self.lower: Vec = (lo[0], lo[1], lo[2])
        self.upper: Vec = (up[0], up[1], up[2])
        self._low_stop = tuple(a + _MARGIN for a in lo)
        self._high_stop = tuple(b - _MARGIN for b in up)
        self._span = tuple(0.45 * (b - a) for a, b in zip(lo, up, strict=True))
        self.buttons = 0
        self.model = ResponseModel()
        self._tremor: Vec = (0.0, 0.0, 0.0)
        self._tremor_dt: float | None = None
        self._tremor_a = self._tremor_c = 0.0
        self._seen = TimedRing(8192, 3)
        # the seen tip a reaction time ago, and 0.1 s before that: looked up every cycle
        self._delayed = Follower(self._seen)
        self._delayed_more = Follower(self._seen)
        # per cycle: s (3), s - s_engage (3), deadman held (1)
        self._hist = TimedRing(1024, 7)
        self._phi = np.zeros(6)
        # scratch vectors of the per-cycle dot products (filled element by element: cheaper
        # than a new array; nothing keeps them past the call that fills them)
        self._e, self._d, self._u, self._w = (np.zeros(3) for _ in range(4))
        self._t_last: float | None = None
        self._next_learn = 0.0
        # what this cycle's look found (the seen tip at _look_q); a new sample clears it
        self._look_q: float | None = None
        self._look_p: Sequence[float] | None = None
        self.phase = "start"
        self._phase_t = self.clock.now()
        self._station = 0
        self._station_t = 0.0
        self._attempt = 0
        self._aim: Vec = (0.0, 0.0, 0.0)
        self._target: Vec | None = None
        self._still_since: float | None = None
        self._stuck_since: float | None = None
        self._clutch_goal: Vec = tuple((a + b) / 2 for a, b in zip(lo, up, strict=True))
        self._probe: list[tuple[Vec, float, int, float]] = []
        self._reached_at: float | None = None
        self._probe_left: float | None = None
        self._probe_origin = self.s
        self._marks: list[tuple[int, float, float, float, float, float]] = []
        #: which stylus axes drive the cutter's speed rather than its position
        self.rate_axes = np.zeros(_ARM, dtype=bool)
        self._rate: tuple[bool, ...] = (False,) * _ARM
        self._rate_any = False
        #: the hand in Cartesian terms, once the probes showed that the cutter follows the
        #: stylus point (a Cartesian strategy); None: the hand thinks in the Omni's joints
        self.cartesian: CartesianHand | None = None
        self._P_engage = np.zeros(3)
        #: the hand's joints at the first engage (the cutter then points straight ahead)
        self._first_engage: np.ndarray | None = None
        self._boost: Vec = (0.0, 0.0, 0.0)
        self._resume = "start"
        self.log: list[tuple[float, str]] = []
        # per station: the red wire's middle part (start, direction as array and floats,
        # its squared length, midpoint) and the station's normal
        self._aims: dict[int, tuple[Any, ...]] = {}

    # -- what the operator sees ---------------------------------------------------------
    def observe(self, t: float, tip: np.ndarray) -> None:
        """The cutter tip (m, base frame) as it is at time ``t`` (the loop calls this after
        every cycle). The operator sees it (a reaction time later), decides, and moves the
        hand: the next :meth:`read` returns the new pose."""
        self._seen.push(t, np.asarray(tip, dtype=float).tolist())
        self._look_q = None
        dt = 0.0 if self._t_last is None else t - self._t_last
        self._t_last = t
        if dt > 0:
            self._act(t, dt)
        self._apply(dt)

    def _look(self, t: float) -> Sequence[float] | None:
        """What the operator sees at ``t``: the tip a reaction time before (None: nothing
        seen yet); looked up once per cycle."""
        q = t - self.skill.reaction_time
        if q != self._look_q:
            self._look_q = q
            self._look_p = self._delayed.at(q)
        return self._look_p

    def _seen_speed(self, t: float) -> float:
        """How fast the seen tip moves (over the last 0.1 s of what is seen), m/s; 0 before
        there is enough to see."""
        p = self._look(t)
        p0 = self._delayed_more.at(t - self.skill.reaction_time - 0.1)
        if p is None or p0 is None:
            return 0.0
        w = self._w
        w[0] = (p[0] - p0[0]) / 0.1
        w[1] = (p[1] - p0[1]) / 0.1
        w[2] = (p[2] - p0[2]) / 0.1
        return _norm(w)

    # -- the Master seam ----------------------------------------------------------------
    def read(self) -> MasterState:
        """The hand (simulated master) as the operator holds it now."""
        return self.hand.read()

    def close(self) -> None:
        self.hand.close()

    # -- the force channel (issue 19): the simulated Omni renders it on the hand --------
    def render_force(self, force: np.ndarray, t: float) -> None:
        self.hand.render_force(force, t)

    def force_off(self, reason: str) -> None:
        self.hand.force_off(reason)

    def rendered_force(self) -> np.ndarray:
        return self.hand.rendered_force()

    @property
    def done(self) -> bool:
        return self.phase == "done"

    # -- the hand ----------------------------------------------------------------------
    def _normal3(self, scale: float) -> Vec:
        """Three draws of ``rng.normal(0.0, scale)``: the values one ``rng.normal(0.0,
        scale, 3)`` call gives at this point of the stream."""
        if scale < 0 or (scale == 0 and math.copysign(1.0, scale) < 0):
            raise ValueError("scale < 0")        # numpy's check: the sign bit, NaN passes
        i = self._normal_at
        buf = self._normals
        if i + 3 > len(buf):
            buf = self._normals = buf[i:] + self.rng.standard_normal(_NORMALS).tolist()
            i = 0
        self._normal_at = i + 3
        return (0.0 + scale * buf[i], 0.0 + scale * buf[i + 1], 0.0 + scale * buf[i + 2])

    def _apply(self, dt: float) -> None:
        tremor = self.skill.tremor
        r0, r1, r2 = self._tremor
        if dt > 0 and tremor > 0:
            if dt != self._tremor_dt:                   # tremor low-passed at ~1.6 Hz
                a = np.exp(-dt / 0.1)
                self._tremor_a, self._tremor_c = float(a), float(np.sqrt(1 - a * a))
                self._tremor_dt = dt
            a, c = self._tremor_a, self._tremor_c
            n0, n1, n2 = self._normal3(tremor)
            r0, r1, r2 = a * r0 + c * n0, a * r1 + c * n1, a * r2 + c * n2
            self._tremor = (r0, r1, r2)
        s0, s1, s2 = self.s
        lo, up = self.lower, self.upper
        s0 = lo[0] if s0 < lo[0] else (up[0] if s0 > up[0] else s0)
        s1 = lo[1] if s1 < lo[1] else (up[1] if s1 > up[1] else s1)
        s2 = lo[2] if s2 < lo[2] else (up[2] if s2 > up[2] else s2)
        self.s = (s0, s1, s2)
        h1 = s1 + r1
        if self.cartesian is not None:
            self._pose_cartesian(s0 + r0, h1, h1 + (s2 + r2))
        elif self._posed and self._set_armature is not None:
            self._set_armature(s0 + r0, h1, h1 + (s2 + r2))
        else:
            pose = self._pose
            pose[0] = s0 + r0
            pose[1] = h1
            pose[2] = h1 + (s2 + r2)
            self.hand.set_joints(pose)
            self._posed = True
        if self.buttons != self._hand_buttons:
            self.hand.set_buttons(self.buttons)
            self._hand_buttons = self.buttons

    def _pose_cartesian(self, theta1: float, theta2: float, theta3: float) -> None:
        """Pose the hand with the stylus axis held along its direction (the gimbal)."""
        assert self.cartesian is not None
        self.cartesian.turn(self._tremor_dt or 0.0)
        pose = self._pose
        pose[0], pose[1], pose[2] = theta1, theta2, theta3
        pose[3], pose[4] = self.cartesian.gimbal(theta1, theta3)
        pose[5] = self.cartesian.roll
        self.hand.set_joints(pose)

    def _press(self, buttons: int) -> None:
        if buttons & DEADMAN and not self.buttons & DEADMAN:
            self.s_engage = self.s
            if self._first_engage is None:
                self._first_engage = self.hand.read().joints.copy()
            if self.cartesian is not None:
                self._P_engage = point(self.s)
        self.buttons = buttons

    def _go(self, phase: str, t: float) -> None:
        self.phase = phase
        self._phase_t = t
        self._still_since = None
        self.log.append((t, phase))

    # -- behaviour ----------------------------------------------------------------------
    def _probe_plan(self) -> list[tuple[Vec, float, int, float]]:
        """Familiarisation: each armature joint a step up and a step down from where the
        hand starts, each held, with a pause back at the start between them."""
        plan: list[tuple[Vec, float, int, float]] = []
        origin = self.s
        for i in range(_ARM):
            for sign in (1.0, -1.0):
                goal = list(origin)
                goal[i] += sign * self.skill.probe
                g0, g1, g2 = (_clip(g, a, b) for g, a, b in
                              zip(goal, self.lower, self.upper, strict=True))
                plan.append(((g0, g1, g2), self.skill.probe_hold, i, sign))
                plan.append((origin, 0.5, -1, 0.0))
        return plan

    def _learn(self, t: float) -> None:
        """One learning sample per window: how far the cutter was seen to move, against
        what the hand did a reaction time and a lag before (see the estimator)."""
        if t < self._next_learn:
            return
        self._next_learn = t + _WINDOW
        tau = self.skill.reaction_time
        pa, pb = self._seen.at(t - tau - _WINDOW), self._seen.at(t - tau)
        h = self._hist
        end = t - tau - _LAG
        ia, im, ib = (h.index_at(end - _WINDOW), h.index_at(end - _WINDOW / 2),
                      h.index_at(end))
        if pa is None or pb is None or ia is None or im is None or ib is None:
            return
        ra, rm, rb = h.v[ia], h.v[im], h.v[ib]
        assert ra is not None and rm is not None and rb is not None
        if not (ra[6] and rm[6] and rb[6]):
            return                       # the deadman was up: the arm did not follow
        phi = self._phi
        phi[:] = (rb[0] - ra[0], rb[1] - ra[1], rb[2] - ra[2],
                  rm[3] * _WINDOW, rm[4] * _WINDOW, rm[5] * _WINDOW)
        if float(phi @ phi) < 1e-8:
            return
        self.model.update(phi, np.array((pb[0] - pa[0], pb[1] - pa[1], pb[2] - pa[2])))

    def _drive(self, t: float, dt: float, target: Vec) -> float:
        """Move the stylus so that the seen cutter goes toward ``target``; returns the
        seen distance (inf before anything is seen)."""
        p = self._look(t)
        if p is None:
            return math.inf
        e = self._e
        e[0] = target[0] - p[0]
        e[1] = target[1] - p[1]
        e[2] = target[2] - p[2]
        dist = _norm(e)
        k = self.skill
        if k.gain == 1.0:
            v, speed = e, dist                   # 1.0 · e is e, bit for bit
        else:
            v = k.gain * e
            speed = _norm(v)
        if speed > k.max_cutter_speed:
            v *= k.max_cutter_speed / speed
        s0, s1, s2 = self.s
        e0, e1, e2 = self.s_engage
        d = (s0 - e0, s1 - e1, s2 - e2)
        if self.cartesian is not None:
            x0, x1, x2 = self._cartesian_velocity(v)
        elif self._rate_any:
            x0, x1, x2 = self._mixed(v, d, dt)
        else:
            db = self._d
            db[0], db[1], db[2] = d
            x0, x1, x2 = self.model.stylus_velocity(v, db, _HORIZON, damping=0.02)
        hi = k.max_joint_speed
        lo = -hi
        x0 = lo if x0 < lo else (hi if x0 > hi else x0)
        x1 = lo if x1 < lo else (hi if x1 > hi else x1)
        x2 = lo if x2 < lo else (hi if x2 > hi else x2)
        n0, n1, n2 = s0 + x0 * dt, s1 + x1 * dt, s2 + x2 * dt
        ls, hs = self._low_stop, self._high_stop
        low = (n0 < ls[0] and x0 < 0, n1 < ls[1] and x1 < 0, n2 < ls[2] and x2 < 0)
        high = (n0 > hs[0] and x0 > 0, n1 > hs[1] and x1 > 0, n2 > hs[2] and x2 > 0)
        if any(low) or any(high):
            # out of stylus range: release, re-centre with room in the direction needed
            self._clutch_goal = tuple(
                (a + b) / 2 + 0.5 * ((b - a) / 2) * (float(lw) - float(hg))
                for a, b, lw, hg in zip(self.lower, self.upper, low, high, strict=True))
            self._resume = self.phase
            self._go("clutch", t)
            return dist
        self.s = (n0, n1, n2)
        return dist

    def _cartesian_velocity(self, v: np.ndarray) -> Vec:
        """The armature joint velocity that moves the stylus point so that the cutter's
        predicted velocity is ``v`` (the response model in stylus-point coordinates)."""
        assert self.cartesian is not None
        u = self.model.stylus_velocity(v, point(self.s) - self._P_engage, _HORIZON,
                                       damping=0.02)
        return self.cartesian.joint_velocity(self.s, np.array(u))

    def _mixed(self, v: np.ndarray, d: Vec, dt: float) -> Vec:
        """Position axes move the stylus at the velocity that gives ``v``; speed axes hold
        the stylus out by the displacement that gives it, like a joystick, pushing further
        while the cutter does not answer (a dead zone) and back to the centre as the error
        closes."""
        x = self.model.mixed_velocity(self._rate, v, 0.02)
        sdot = [0.0, 0.0, 0.0]
        boost = [0.0, 0.0, 0.0]
        for i in range(_ARM):
            xi = x[i]
            if self._rate[i]:
                # joystick axis: displacement x (+ a boost that grows while the demand
                # persists)
                b = self._boost[i]
                b = (b if _sign(xi) == _sign(b) else 0.0) + 0.4 * xi * dt
                span = self._span[i]
                boost[i] = b
                sdot[i] = (_clip(xi + b, -span, span) - d[i]) / 0.25
            else:
                sdot[i] = xi
        self._boost = (boost[0], boost[1], boost[2])
        return (sdot[0], sdot[1], sdot[2])

    def _towards(self, goal: Vec, dt: float) -> bool:
        """Move the stylus joints straight toward ``goal`` at the top joint speed."""
        s0, s1, s2 = self.s
        d0, d1, d2 = goal[0] - s0, goal[1] - s1, goal[2] - s2
        n = max(abs(d0), abs(d1), abs(d2))
        lim = self.skill.max_joint_speed * dt
        if n <= lim:
            self.s = (goal[0], goal[1], goal[2])
            return True
        f = lim / n
        self.s = (s0 + d0 * f, s1 + d1 * f, s2 + d2 * f)
        return False

    def _station_aim(self) -> tuple[Vec, Vec]:
        """Where the operator aims: the point of the red wire's middle part closest to
        where the cutter is seen, plus the aim error of this attempt; and the station's
        normal. A person cuts a wire anywhere along its middle, not at one point."""
        geometry = self._aims.get(self._station)
        if geometry is None:
            st = self.task.scene.stations[self._station]
            wire = st.red_wire
            a = wire.a + 0.25 * (wire.b - wire.a)
            b = wire.b - 0.25 * (wire.b - wire.a)
            ab = b - a
            geometry = (tuple(a.tolist()), ab, tuple(ab.tolist()), np.dot(ab, ab),
                        tuple(((a + b) / 2.0).tolist()), tuple(st.normal.tolist()))
            self._aims[self._station] = geometry
        a, ab, (u0, u1, u2), ab2, mid, normal = geometry
        p = self._look(self._t_last) if self._t_last is not None else None
        if p is None:
            p0, p1, p2 = mid
        else:
            a0, a1, a2 = a
            u = self._u
            u[0] = p[0] - a0
            u[1] = p[1] - a1
            u[2] = p[2] - a2
            w = float(u.dot(ab) / ab2)
            w = 0.0 if w < 0.0 else (1.0 if w > 1.0 else w)
            p0, p1, p2 = a0 + w * u0, a1 + w * u1, a2 + w * u2
        m0, m1, m2 = self._aim
        return (p0 + m0, p1 + m1, p2 + m2), normal

    def _still(self, t: float, ok: bool) -> bool:
        if not ok:
            self._still_since = None
            return False
        if self._still_since is None:
            self._still_since = t
        return t - self._still_since >= self.skill.dwell

    def _act(self, t: float, dt: float) -> None:
        k = self.skill
        held = bool(self.buttons & DEADMAN)
        s0, s1, s2 = self.s
        e0, e1, e2 = self.s_engage
        if self.cartesian is not None:
            P = point(self.s).tolist()
            E = self._P_engage
            self._hist.push(t, (P[0], P[1], P[2], P[0] - float(E[0]), P[1] - float(E[1]),
                                P[2] - float(E[2]), 1.0 if held else 0.0))
        else:
            self._hist.push(t, (s0, s1, s2, s0 - e0, s1 - e1, s2 - e2, 1.0 if held else 0.0))
        phase = self.phase
        if t >= self._next_learn and phase not in ("start", "clutch", "done"):
            self._learn(t)
        since = t - self._phase_t
        if phase in ("transit", "approach", "align", "lift", "retreat"):
            self._run_move(t, dt)
        elif phase == "probe":
            self._run_probe(t, dt, since)
        elif phase == "start":
            # take the stylus out of the inkwell to the middle of its range, then engage
            if self._towards(self._clutch_goal, dt) and since >= 0.5:
                self._press(DEADMAN)
                if since >= 1.0:
                    self._probe_origin = self.s
                    self._probe = self._probe_plan()
                    self._go("probe", t)
        elif phase == "clutch":
            self._press(0)
            if self._towards(self._clutch_goal, dt) and since > 0.3:
                self._press(DEADMAN)
                self._go("engage", t)
        elif phase == "engage":
            if since >= 0.3:
                self._go(self._resume, t)
        elif phase == "next":
            if self._station >= len(self.task.scene.stations):
                self._press(0)
                self._go("done", t)
                return
            self._attempt = 0
            self._aim = self._normal3(k.aim_error)
            if self.cartesian is not None:       # point the cutter into the station's face
                normal = self.task.scene.stations[self._station].normal
                self.cartesian.aim(math.asin(max(-1.0, min(1.0, float(normal[2])))))
            self._station_t = t
            self._go("transit", t)
        elif phase == "cut":
            self._run_cut(t, since)

    def _run_probe(self, t: float, dt: float, since: float) -> None:
        """Follow the probe plan: to each waypoint at the top joint speed, then hold."""
        if not self._probe:
            self._understand_probes()
            self._station = 0
            self._go("next", t)
            return
        goal, hold, axis, sign = self._probe[0]
        if self._reached_at is None:
            if self._probe_left is None:
                self._probe_left = t
            if self._towards(goal, dt):
                self._reached_at = t
        elif t - self._reached_at >= hold:
            if axis >= 0:
                assert self._probe_left is not None
                self._marks.append((axis, sign, abs(goal[axis] - self._probe_origin[axis]),
                                    self._probe_left, self._reached_at, t))
            self._probe.pop(0)
            self._reached_at = None
            self._probe_left = None

    def _understand_probes(self) -> None:
        """What the familiarisation showed, axis by axis: does the cutter move to a new
        place and stay (position control), or keep moving while the stylus is held out
        (speed control)? The position part keeps what the learning made of the probes;
        a speed axis gets the drift the probes showed."""
        M = self.model.M.copy()
        R = np.zeros((3, _ARM))
        rate = np.zeros(_ARM, dtype=bool)
        for axis in range(_ARM):
            marks = [m for m in self._marks if m[0] == axis]
            pos, drift, n = np.zeros(3), np.zeros(3), 0
            for _, sign, step, left, reached, end in marks:
                # the position answer has settled (the smoothing) by 60 % of the hold; a
                # speed answer keeps going at the same pace to its end
                mid = reached + 0.6 * (end - reached)
                seen = [self._seen.at(x) for x in (left, mid, end)]
                if any(x is None for x in seen) or step <= 0:
                    continue
                p0, pm, pe = (np.array(x, dtype=float) for x in seen)
                pos += sign * (pm - p0) / step
                drift += sign * (pe - pm) / (end - mid) / step
                n += 1
            if n == 0:
                continue
            pos /= n
            drift /= n
            # moving on by more than a third of its step per second: speed control
            if float(np.linalg.norm(drift)) > float(np.linalg.norm(pos)) / 3.0:
                rate[axis] = True
                R[:, axis] = drift
                M[:, axis] = 0.0
        self.rate_axes = rate
        self._rate = tuple(bool(r) for r in rate)
        self._rate_any = any(self._rate)
        if rate.any():
            self.model.seed(M, R)
            self.model.structure = np.concatenate([~rate, rate])
        else:
            self._think_cartesian()

    def _probe_steps(self) -> tuple[np.ndarray, np.ndarray]:
        """Per probe: how far the stylus point moved (3, n) and how far the cutter was
        seen to move by the time it had settled (3, n)."""
        origin = self._probe_origin
        P0 = point(origin)
        stylus, tip = [], []
        for axis, sign, step, left, reached, end in self._marks:
            mid = reached + 0.6 * (end - reached)
            a, b = self._seen.at(left), self._seen.at(mid)
            if a is None or b is None or step <= 0:
                continue
            goal = list(origin)
            goal[axis] += sign * step
            stylus.append(point(goal) - P0)
            tip.append(np.array(b, dtype=float) - np.array(a, dtype=float))
        if not stylus:
            return np.zeros((3, 0)), np.zeros((3, 0))
        return np.array(stylus).T, np.array(tip).T

    def _think_cartesian(self) -> None:
        """If the probes showed the cutter following the stylus point, turned and scaled
        (:func:`~modelctl.operator.cartesian_hand.fit_cartesian`), aim in Cartesian terms
        from now on: the response model in stylus-point coordinates, seeded with that map,
        and the stylus pointing the way it points now."""
        A = fit_cartesian(*self._probe_steps())
        if A is None:
            return
        first = self._first_engage
        self.cartesian = CartesianHand(stylus_direction(self.hand.read().joints), self._pose[5],
                                       None if first is None else stylus_direction(first))
        self.model = ResponseModel()
        self.model.seed(A, np.zeros((3, _ARM)))
        self.model.structure = np.array([True] * _ARM + [False] * _ARM)
        self._hist = TimedRing(1024, 7)          # what it did, from now on in stylus points
        self._P_engage = point(self.s_engage)

    def _run_move(self, t: float, dt: float) -> None:
        """Transit above the station, approach along its normal, align on the red wire;
        after the cut (or on giving up) retreat the way it came. A person who sees the
        cutter stuck (the guard holding it) lifts it and tries again."""
        k = self.skill
        phase = self.phase
        if t - self._station_t > k.patience and phase != "retreat":
            self._retreat(t)
            return
        aim, normal = self._station_aim()
        if phase == "transit":
            dist = self._drive(t, dt, self._via(aim, normal))
            if dist < 0.04:
                self._go("approach", t)
        elif phase == "approach":
            c = k.standoff
            dist = self._drive(t, dt, (aim[0] + c * normal[0], aim[1] + c * normal[1],
                                       aim[2] + c * normal[2]))
            if self._still(t, dist < 0.02 and self._seen_speed(t) < 3 * k.stillness):
                self._go("align", t)
        elif phase == "align":
            dist = self._drive(t, dt, aim)
            # still enough: seen within the precision for the whole dwell (the tremor moves
            # the seen tip too, so its speed is no measure of it)
            if self._still(t, dist < k.precision):
                self._go("cut", t)
        elif phase == "lift":
            assert self._target is not None
            dist = self._drive(t, dt, self._target)
            if dist < 0.03 or t - self._phase_t > 4.0:
                self._go("transit", t)
            return
        else:                                                  # retreat
            assert self._target is not None
            dist = self._drive(t, dt, self._target)
            if dist < 0.04 or t - self._phase_t > 10.0:
                self._station += 1
                self._go("next", t)
            return
        if self.phase == "clutch":
            return
        # stuck: far from the goal and not moving for a while
        if dist > 0.03 and self._seen_speed(t) < 0.005:
            if self._stuck_since is None:
                self._stuck_since = t
            elif t - self._stuck_since > 2.5:
                self._stuck_since = None
                p = self._look(t)
                b0, b1, b2 = p if p is not None else aim
                self._target = (b0 + 0.0 + 0.05 * normal[0], b1 + 0.0 + 0.05 * normal[1],
                                b2 + 0.08 + 0.05 * normal[2])
                self._go("lift", t)
        else:
            self._stuck_since = None

    def _via(self, aim: Sequence[float], normal: Vec) -> Vec:
        """The point a person aims for first: out along the station's normal and above."""
        c = 2.5 * self.skill.standoff
        return (aim[0] + c * normal[0] + 0.0, aim[1] + c * normal[1] + 0.0,
                aim[2] + c * normal[2] + 0.10)

    def _run_cut(self, t: float, since: float) -> None:
        if since < 0.15:
            self._press(DEADMAN | CUT)
            return
        self._press(DEADMAN)
        if since < 0.15 + self.skill.reaction_time + 0.3:
            return
        progress = self.task.progress[self._station]
        if progress.red_cut or progress.lost is not None:
            self._retreat(t)
            return
        self._attempt += 1
        if self._attempt >= self.skill.attempts:
            self._retreat(t)
            return
        self._aim = self._normal3(self.skill.aim_error)
        self._go("align", t)

    def _retreat(self, t: float) -> None:
        p = self._look(t)
        aim, normal = self._station_aim()
        self._target = self._via(p if p is not None else aim, normal)
        self._go("retreat", t)
