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

import collections
from typing import Any, Protocol

import numpy as np

from modelctl.operator.estimator import ResponseModel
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
_LAG = 0.15
#: horizon of the speed part of the response model, s
_HORIZON = 0.5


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
        self._seen: collections.deque[tuple[float, np.ndarray]] = collections.deque(maxlen=4096)
        self._hist: collections.deque[tuple[float, np.ndarray, np.ndarray, bool]] = \
            collections.deque(maxlen=4096)
        self._t_last: float | None = None
        self.phase = "start"
        self._phase_t = self.clock.now()
        self._station = 0
        self._station_t = 0.0
        self._attempt = 0
        self._aim = np.zeros(3)
        self._target: np.ndarray | None = None
        self._still_since: float | None = None
        self._probe: list[np.ndarray] = self._probe_plan()
        self._resume = "start"
        self.log: list[tuple[float, str]] = []

    # -- what the operator sees ---------------------------------------------------------
    def observe(self, t: float, tip: np.ndarray) -> None:
        """The cutter tip (m, base frame) as it is at time ``t`` (the loop calls this)."""
        self._seen.append((t, tip.copy()))

    def _seen_at(self, t: float) -> np.ndarray | None:
        for ts, p in reversed(self._seen):
            if ts <= t:
                return p
        return None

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
        t = self.clock.now()
        dt = 0.0 if self._t_last is None else t - self._t_last
        self._t_last = t
        if dt > 0:
            self._act(t, dt)
        self._apply(dt)
        state = self.hand.read()
        return state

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
    def _probe_plan(self) -> list[np.ndarray]:
        """Familiarisation: each armature joint a step up and a step down, held."""
        plan = []
        for i in range(_ARM):
            for sign in (1.0, -1.0):
                step = np.zeros(_ARM)
                step[i] = sign * self.skill.probe
                plan.append(step)
        return plan

    def _learn(self, t: float) -> None:
        """One learning sample: the seen cutter velocity against what the hand did."""
        p, v = self._seen_now(t)
        if p is None:
            return
        when = t - self.skill.reaction_time - 0.05 - _LAG
        past = [h for h in self._hist if h[0] <= when]
        if len(past) < 12:
            return
        t1, s1, d1, held1 = past[-1]
        t0, s0, _, held0 = past[-11]
        if not (held1 and held0) or t1 <= t0:
            return
        sdot = (s1 - s0) / (t1 - t0)
        phi = np.concatenate([sdot, d1])
        if float(phi @ phi) < 1e-6:
            return
        self.model.update(phi, v)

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
        sdot = self.model.stylus_velocity(v, d, _HORIZON, damping=0.02)
        np.clip(sdot, -k.max_joint_speed, k.max_joint_speed, out=sdot)
        nxt = self.s + sdot * dt
        margin = 0.04
        if ((nxt < self.lower + margin) & (sdot < 0)).any() or \
                ((nxt > self.upper - margin) & (sdot > 0)).any():
            self._resume = self.phase
            self._go("clutch", t)
            return dist
        self.s = nxt
        return dist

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
        st = self.task.scene.stations[self._station]
        return st.red_wire.midpoint + self._aim, st.normal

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
        self._hist.append((t, self.s.copy(), self.s - self.s_engage, held))
        if self.phase not in ("start", "clutch", "done"):
            self._learn(t)
        since = t - self._phase_t
        if self.phase == "start":
            self._press(DEADMAN)
            if since >= 0.5:
                self._probe_origin = self.s.copy()
                self._go("probe", t)
        elif self.phase == "probe":
            self._run_probe(t, dt, since)
        elif self.phase == "clutch":
            self._press(0)
            if self._towards(self.home_s, dt) and since > 0.3:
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
            self._go("approach", t)
        elif self.phase in ("approach", "align", "retreat"):
            self._run_move(t, dt)
        elif self.phase == "cut":
            self._run_cut(t, since)

    def _run_probe(self, t: float, dt: float, since: float) -> None:
        k = self.skill
        if not self._probe:
            if self._towards(self._probe_origin, dt) and since > 0.5:
                self._station = 0
                self._go("next", t)
            return
        goal = self._probe_origin + self._probe[0]
        np.clip(goal, self.lower, self.upper, out=goal)
        reached = self._towards(goal, dt)
        if reached and since > k.probe_hold + float(np.abs(self._probe[0]).max()
                                                    / k.max_joint_speed):
            back = self._towards(self._probe_origin, dt)
            if back:
                self._probe.pop(0)
                self._phase_t = t

    def _run_move(self, t: float, dt: float) -> None:
        k = self.skill
        if t - self._station_t > k.patience and self.phase != "retreat":
            self._retreat(t)
            return
        aim, normal = self._station_aim()
        if self.phase == "approach":
            target = aim + k.standoff * normal
            dist = self._drive(t, dt, target)
            _, v = self._seen_now(t)
            if self._still(t, dist < 0.02 and float(np.linalg.norm(v)) < 2 * k.stillness):
                self._go("align", t)
        elif self.phase == "align":
            dist = self._drive(t, dt, aim)
            _, v = self._seen_now(t)
            if self._still(t, dist < k.precision and float(np.linalg.norm(v)) < k.stillness):
                self._go("cut", t)
        else:
            assert self._target is not None
            dist = self._drive(t, dt, self._target)
            if dist < 0.03 or t - self._phase_t > 10.0:
                self._station += 1
                self._go("next", t)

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
        self._target = base + self.skill.standoff * 1.5 * normal + np.array([0.0, 0.0, 0.05])
        self._go("retreat", t)
