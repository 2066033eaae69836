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
"""

from __future__ import annotations

from typing import Any, Protocol

import numpy as np

from modelctl.operator.estimator import ResponseModel
from modelctl.operator.history import TimedRing
from modelctl.operator.skill import OperatorSkill
from modelctl.scene.task import TaskState
from modelctl.seams import CUT, DEADMAN, MasterState


class Hand(Protocol):
    """What the operator holds: a simulated master it can set (a simulated Omni, whose
    ``ranges.bounds()`` are those of θ1, θ2, the relative elbow θ3 − θ2, θ4 … θ6)."""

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
        self.n_joints = hand.n_joints
        first = hand.read()
        self.home = first.joints.copy()
        self.joints = first.joints.copy()
        # the hand's intended armature joints (θ1, θ2, θ3 − θ2)
        self.s = np.array([first.joints[0], first.joints[1],
                           first.joints[2] - first.joints[1]])
        self.home_s = self.s.copy()
        self.s_engage = self.s.copy()
        lower, upper = hand.ranges.bounds()
        self.lower = np.asarray(lower, dtype=float)[:_ARM]
        self.upper = np.asarray(upper, dtype=float)[:_ARM]
        self.buttons = 0
        self.model = ResponseModel()
        self._tremor = np.zeros(_ARM)
        self._seen = TimedRing(8192, 3)
        # per cycle: s (3), s - s_engage (3), deadman held (1)
        self._hist = TimedRing(1024, 7)
        self._rec = np.zeros(7)
        self._phi = np.zeros(6)
        self._t_last: float | None = None
        self._next_learn = 0.0
        self.phase = "start"
        self._phase_t = self.clock.now()
        self._station = 0
        self._station_t = 0.0
        self._attempt = 0
        self._aim = np.zeros(3)
        self._target: np.ndarray | None = None
        self._still_since: float | None = None
        self._stuck_since: float | None = None
        self._clutch_goal = (self.lower + self.upper) / 2
        self._probe: list[tuple[np.ndarray, float]] = []
        self._reached_at: float | None = None
        self._probe_left: float | None = None
        self._probe_origin = self.s.copy()
        self._marks: list[tuple[int, float, float, float, float, float]] = []
        #: which stylus axes drive the cutter's speed rather than its position
        self.rate_axes = np.zeros(_ARM, dtype=bool)
        self._boost = np.zeros(_ARM)
        self._resume = "start"
        self.log: list[tuple[float, str]] = []

    # -- what the operator sees ---------------------------------------------------------
    def observe(self, t: float, tip: np.ndarray) -> None:
        """The cutter tip (m, base frame) as it is at time ``t`` (the loop calls this after
        every cycle). The operator sees it (a reaction time later), decides, and moves the
        hand: the next :meth:`read` returns the new pose."""
        self._seen.push(t, tip)
        dt = 0.0 if self._t_last is None else t - self._t_last
        self._t_last = t
        if dt > 0:
            self._act(t, dt)
        self._apply(dt)

    def _seen_at(self, t: float) -> np.ndarray | None:
        return self._seen.at(t)

    def _seen_now(self, t: float) -> tuple[np.ndarray | None, np.ndarray]:
        """What the operator sees now (the tip a reaction time ago) and its velocity."""
        tau = self.skill.reaction_time
        p = self._seen_at(t - tau)
        p0 = self._seen_at(t - tau - 0.1)
        if p is None or p0 is None:
            return p, np.zeros(3)
        return p, (p - p0) / 0.1

    # -- the Master seam ----------------------------------------------------------------
    def read(self) -> MasterState:
        """The hand (simulated master) as the operator holds it now."""
        return self.hand.read()

    def close(self) -> None:
        self.hand.close()

    @property
    def done(self) -> bool:
        return self.phase == "done"

    # -- the hand ----------------------------------------------------------------------
    def _apply(self, dt: float) -> None:
        if dt > 0 and self.skill.tremor > 0:
            a = np.exp(-dt / 0.1)                       # tremor low-passed at ~1.6 Hz
            self._tremor = a * self._tremor + np.sqrt(1 - a * a) * self.rng.normal(
                0.0, self.skill.tremor, _ARM)
        np.clip(self.s, self.lower, self.upper, out=self.s)
        hand = self.s + self._tremor
        self.joints[0] = hand[0]
        self.joints[1] = hand[1]
        self.joints[2] = hand[1] + hand[2]
        self.hand.set_joints(self.joints)
        self.hand.set_buttons(self.buttons)

    def _press(self, buttons: int) -> None:
        if buttons & DEADMAN and not self.buttons & DEADMAN:
            self.s_engage = self.s.copy()
        self.buttons = buttons

    def _go(self, phase: str, t: float) -> None:
        self.phase = phase
        self._phase_t = t
        self._still_since = None
        self.log.append((t, phase))

    # -- behaviour ----------------------------------------------------------------------
    def _probe_plan(self) -> list[tuple[np.ndarray, float]]:
        """Familiarisation: each armature joint a step up and a step down from where the
        hand starts, each held, with a pause back at the start between them."""
        plan = []
        origin = self.s.copy()
        for i in range(_ARM):
            for sign in (1.0, -1.0):
                goal = origin.copy()
                goal[i] += sign * self.skill.probe
                np.clip(goal, self.lower, self.upper, out=goal)
                plan.append((goal, self.skill.probe_hold, i, sign))
                plan.append((origin.copy(), 0.5, -1, 0.0))
        return plan

    def _learn(self, t: float) -> None:
        """One learning sample per window: how far the cutter was seen to move, against
        what the hand did a reaction time and a lag before (see the estimator)."""
        if t < self._next_learn:
            return
        self._next_learn = t + _WINDOW
        tau = self.skill.reaction_time
        pa, pb = self._seen_at(t - tau - _WINDOW), self._seen_at(t - tau)
        h = self._hist
        end = t - tau - _LAG
        ia, im, ib = (h.index_at(end - _WINDOW), h.index_at(end - _WINDOW / 2),
                      h.index_at(end))
        if pa is None or pb is None or ia is None or im is None or ib is None:
            return
        ra, rm, rb = h.v[ia], h.v[im], h.v[ib]
        if not (ra[6] and rm[6] and rb[6]):
            return                       # the deadman was up: the arm did not follow
        phi = self._phi
        np.subtract(rb[:3], ra[:3], out=phi[:3])
        np.multiply(rm[3:6], _WINDOW, out=phi[3:])
        if float(phi @ phi) < 1e-8:
            return
        self.model.update(phi, pb - pa)

    def _drive(self, t: float, dt: float, target: np.ndarray) -> float:
        """Move the stylus so that the seen cutter goes toward ``target``; returns the
        seen distance (inf before anything is seen)."""
        p, _ = self._seen_now(t)
        if p is None:
            return np.inf
        e = target - p
        dist = float(np.linalg.norm(e))
        k = self.skill
        v = k.gain * e
        speed = float(np.linalg.norm(v))
        if speed > k.max_cutter_speed:
            v *= k.max_cutter_speed / speed
        d = self.s - self.s_engage
        if self.rate_axes.any():
            sdot = self._mixed(v, d, dt)
        else:
            sdot = self.model.stylus_velocity(v, d, _HORIZON, damping=0.02)
        np.clip(sdot, -k.max_joint_speed, k.max_joint_speed, out=sdot)
        nxt = self.s + sdot * dt
        margin = 0.04
        low = (nxt < self.lower + margin) & (sdot < 0)
        high = (nxt > self.upper - margin) & (sdot > 0)
        if low.any() or high.any():
            # out of stylus range: release, re-centre with room in the direction needed
            mid, half = (self.lower + self.upper) / 2, (self.upper - self.lower) / 2
            self._clutch_goal = mid + 0.5 * half * (low.astype(float) - high.astype(float))
            self._resume = self.phase
            self._go("clutch", t)
            return dist
        self.s = nxt
        return dist

    def _mixed(self, v: np.ndarray, d: np.ndarray, dt: float) -> np.ndarray:
        """Position axes move the stylus at the velocity that gives ``v``; speed axes hold
        the stylus out by the displacement that gives it, like a joystick, pushing further
        while the cutter does not answer (a dead zone) and back to the centre as the error
        closes."""
        rate = self.rate_axes
        A = np.where(rate[None, :], self.model.R, self.model.M)
        AtA = A.T @ A
        scale = max(float(np.trace(AtA)) / 3.0, 1e-9)
        x = np.linalg.solve(AtA + np.eye(_ARM) * 0.02 * scale, A.T @ v)
        sdot = np.where(rate, 0.0, x)
        # joystick axes: displacement x (+ a boost that grows while the demand persists)
        same = np.sign(x) == np.sign(self._boost)
        self._boost = np.where(rate & same, self._boost, 0.0)
        self._boost += np.where(rate, 0.4 * x * dt, 0.0)
        span = 0.45 * (self.upper - self.lower)
        want = np.clip(x + self._boost, -span, span)
        sdot = np.where(rate, (want - d) / 0.25, sdot)
        return sdot

    def _towards(self, goal: np.ndarray, dt: float) -> bool:
        """Move the stylus joints straight toward ``goal`` at the top joint speed."""
        step = goal - self.s
        n = float(np.abs(step).max())
        lim = self.skill.max_joint_speed * dt
        if n <= lim:
            self.s = goal.copy()
            return True
        self.s = self.s + step * (lim / n)
        return False

    def _station_aim(self) -> tuple[np.ndarray, np.ndarray]:
        """Where the operator aims: the point of the red wire's middle part closest to
        where the cutter is seen, plus the aim error of this attempt; and the station's
        normal. A person cuts a wire anywhere along its middle, not at one point."""
        st = self.task.scene.stations[self._station]
        wire = st.red_wire
        a = wire.a + 0.25 * (wire.b - wire.a)
        b = wire.b - 0.25 * (wire.b - wire.a)
        p = self._seen_at(self._t_last - self.skill.reaction_time) \
            if self._t_last is not None else None
        if p is None:
            point = (a + b) / 2.0
        else:
            ab = b - a
            w = float(np.clip(np.dot(p - a, ab) / np.dot(ab, ab), 0.0, 1.0))
            point = a + w * ab
        return point + self._aim, st.normal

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
        rec = self._rec
        rec[:3] = self.s
        np.subtract(self.s, self.s_engage, out=rec[3:6])
        rec[6] = 1.0 if held else 0.0
        self._hist.push(t, rec)
        if self.phase not in ("start", "clutch", "done"):
            self._learn(t)
        since = t - self._phase_t
        if self.phase == "start":
            # take the stylus out of the inkwell to the middle of its range, then engage
            if self._towards(self._clutch_goal, dt) and since >= 0.5:
                self._press(DEADMAN)
                if since >= 1.0:
                    self._probe_origin = self.s.copy()
                    self._probe = self._probe_plan()
                    self._go("probe", t)
        elif self.phase == "probe":
            self._run_probe(t, dt, since)
        elif self.phase == "clutch":
            self._press(0)
            if self._towards(self._clutch_goal, dt) and since > 0.3:
                self._press(DEADMAN)
                self._go("engage", t)
        elif self.phase == "engage":
            if since >= 0.3:
                self._go(self._resume, t)
        elif self.phase == "next":
            if self._station >= len(self.task.scene.stations):
                self._press(0)
                self._go("done", t)
                return
            self._attempt = 0
            self._aim = self.rng.normal(0.0, k.aim_error, 3)
            self._station_t = t
            self._go("transit", t)
        elif self.phase in ("transit", "approach", "align", "lift", "retreat"):
            self._run_move(t, dt)
        elif self.phase == "cut":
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
                p0, pm, pe = (self._seen_at(x) for x in (left, mid, end))
                if p0 is None or pm is None or pe is None or step <= 0:
                    continue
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
        if rate.any():
            self.model.seed(M, R)
            self.model.structure = np.concatenate([~rate, rate])

    def _run_move(self, t: float, dt: float) -> None:
        """Transit above the station, approach along its normal, align on the red wire;
        after the cut (or on giving up) retreat the way it came. A person who sees the
        cutter stuck (the guard holding it) lifts it and tries again."""
        k = self.skill
        if t - self._station_t > k.patience and self.phase != "retreat":
            self._retreat(t)
            return
        aim, normal = self._station_aim()
        _, v = self._seen_now(t)
        speed = float(np.linalg.norm(v))
        if self.phase == "transit":
            dist = self._drive(t, dt, self._via(aim, normal))
            if dist < 0.04:
                self._go("approach", t)
        elif self.phase == "approach":
            dist = self._drive(t, dt, aim + k.standoff * normal)
            if self._still(t, dist < 0.02 and speed < 3 * k.stillness):
                self._go("align", t)
        elif self.phase == "align":
            dist = self._drive(t, dt, aim)
            # still enough: seen within the precision for the whole dwell (the tremor moves
            # the seen tip too, so its speed is no measure of it)
            if self._still(t, dist < k.precision):
                self._go("cut", t)
        elif self.phase == "lift":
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
        if dist > 0.03 and speed < 0.005:
            if self._stuck_since is None:
                self._stuck_since = t
            elif t - self._stuck_since > 2.5:
                self._stuck_since = None
                p, _ = self._seen_now(t)
                base = p if p is not None else aim
                self._target = base + np.array([0.0, 0.0, 0.08]) + 0.05 * normal
                self._go("lift", t)
        else:
            self._stuck_since = None

    def _via(self, aim: np.ndarray, normal: np.ndarray) -> np.ndarray:
        """The point a person aims for first: out along the station's normal and above."""
        return aim + 2.5 * self.skill.standoff * normal + np.array([0.0, 0.0, 0.10])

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
        self._aim = self.rng.normal(0.0, self.skill.aim_error, 3)
        self._go("align", t)

    def _retreat(self, t: float) -> None:
        p, _ = self._seen_now(t)
        _, normal = self._station_aim()
        base = p if p is not None else self._station_aim()[0]
        self._target = self._via(base, normal)
        self._go("retreat", t)
