"""The teleoperation loop of thesis Figure 5.1, at a fixed rate, on one clock it owns.

Each cycle: read the master → (deadman held) the strategy's command (§6) → the EWMA
(eq. 7.2) and a rate limit at the joints' velocity limits → the safety guard (FK, table,
spheres, stations, optional QP; §8) → the arm (one step command per joint on the bus) →
the task (cuts, knock-overs) → the log. Every part is built once and handed in; the loop
wires them together and allocates nothing per cycle that it can reuse.

Fail safe: a stale, NaN or wrongly sized master reading, a driver error, a tracking error
beyond its bound, too many missed deadlines (real time), a violation seen by the bus
monitor, Ctrl-C or any unexpected error ends the session with a halted arm and a one-line
reason (:class:`~modelctl.loop.halt.Halt`); nothing the guard did not pass is ever sent.

The deadman (white button): the arm moves only while it is held; on release it holds where
it was sent last; on the next press the strategy captures the master–slave offset again
(clutching) and the smoothing restarts from the held configuration, so nothing jumps.
"""

from __future__ import annotations

import contextlib
import gc
import math
import time
from collections.abc import Callable, Sequence
from dataclasses import dataclass, field
from typing import Any, Protocol

import numpy as np

from hardware.priority import raise_priority
from modelctl.kinematics.points import FramePoints
from modelctl.loop.halt import Halt
from modelctl.loop.runlog import RunLog
from modelctl.loop.settings import LoopSettings
from modelctl.loop.timing import CycleTiming
from modelctl.model import RobotModel
from modelctl.safety.guard import SafetyGuard
from modelctl.safety.verdict import Status
from modelctl.scene.contact import ContactCheck
from modelctl.scene.task import TaskState
from modelctl.seams import Arm, Clock, DeviceError, Master, SlaveState, Strategy

#: the ``status`` written while the deadman is released (the arm holds, nothing judged)
RELEASED = "released"
STATUS_NAMES: tuple[str, ...] = (*(s.value for s in Status), RELEASED)
_STATUS_CODE = {name: float(k) for k, name in enumerate(STATUS_NAMES)}
#: rules whose margin is a distance to an obstacle (used for the strategies' clearance)
_OBSTACLE_RULES = ("table", "self_collision")


class Smoother(Protocol):
    """What the loop needs of the smoothing (eq. 7.2): ``reset(q)`` and ``step(u) -> q``."""

    def reset(self, q: np.ndarray) -> None: ...

    def step(self, u: np.ndarray) -> np.ndarray: ...


@dataclass
class LoopParts:
    """Everything a session is made of, built once (see :mod:`modelctl.loop.session`)."""

    model: RobotModel
    guard: SafetyGuard
    strategy: Strategy
    smoother: Smoother
    master: Master
    arm: Arm
    clock: Clock
    settings: LoopSettings = field(default_factory=LoopSettings)
    task: TaskState | None = None
    contact: ContactCheck | None = None
    monitor: Any = None
    tip_frame: str = "tcp"
    log: RunLog | None = None
    #: called after every cycle with (t, measured tip) — what an operator at the arm sees
    observers: Sequence[Callable[[float, np.ndarray], None]] = ()
    #: called once per cycle with the loop itself (progress line, live view); must not block
    watchers: Sequence[Callable[[TeleopLoop], None]] = ()
    #: joint speeds the command may ask for (rad/s or m/s; None: the model's velocity
    #: limits × 0.98): the smoothed command is rate-limited toward, never beyond, them
    rate_limit: np.ndarray | None = None
    #: the joint range commands are kept in (default: the model's limits); give the guard's
    #: (the URDF's less its margin) so that a command at a limit is followed, not refused
    lower: np.ndarray | None = None
    upper: np.ndarray | None = None
    #: what was run (URDF, scene, strategy, ...): copied into the summary and the run folder
    setup: dict[str, Any] = field(default_factory=dict)
    #: force feedback (``modelctl.feedback.law.FeedbackLaw``) rendered on the master; None:
    #: off (the master is an input only)
    feedback: Any = None



#: the longest the loop waits at start for a fresh master reading on the real clock, s
FRESH_WAIT = 0.2

def strategy_log_fields(strategy: object) -> tuple[str, ...]:
    """The names of a strategy's own log columns (``Strategy.log_fields``; none if it has
    no ``log_values``)."""
    fields = getattr(strategy, "log_fields", ())
    if not fields or not callable(getattr(strategy, "log_values", None)):
        return ()
    return tuple(str(f) for f in fields)

class TeleopLoop:
    """Run with :meth:`run`; the result is :meth:`summary`."""

    def __init__(self, parts: LoopParts) -> None:
        self.p = parts
        m = parts.model
        nv = m.nv
        self.nv = nv
        self.tip_id = m.frame_id(parts.tip_frame)
        self._tip_points = FramePoints(m, (self.tip_id,))
        self.q_sent = np.zeros(nv)
        self.q_meas = np.zeros(nv)
        self.q_start = np.zeros(nv)
        self.q_cmd = np.zeros(nv)
        self.q_prev = np.zeros(nv)
        self._step = np.zeros(nv)
        vmax = (np.asarray(parts.rate_limit, dtype=float) if parts.rate_limit is not None
                else np.asarray(m.velocity_limit, dtype=float) * 0.98)
        self._vmax = np.where(np.isfinite(vmax) & (vmax > 0), vmax, np.inf)
        self._dmax = np.zeros(nv)
        self.tip = np.zeros(3)
        #: the force asked of the master this cycle and the one it rendered (N, device frame)
        self.force = np.zeros(3)
        self.rendered = np.zeros(3)
        #: the rendered force as the arm feels it: N, world frame, at the cutter tip
        self.push = np.zeros(3)
        self._push_dq = np.zeros(self.nv)
        self._push_q = np.zeros(self.nv)
        self._force_cycles = 0
        self._force_max = 0.0
        self._lower = np.array(m.lower if parts.lower is None else parts.lower, dtype=float)
        self._upper = np.array(m.upper if parts.upper is None else parts.upper, dtype=float)
        self.slave = SlaveState(0.0, self.q_meas, self.q_sent, math.inf,
                                self._lower.copy(), self._upper.copy())
        names = parts.guard.verdict.rule_names
        self._obstacles = np.array([k for k, n in enumerate(names)
                                    if n in _OBSTACLE_RULES or n.startswith("station:")],
                                   dtype=int)
        self.timing = CycleTiming()
        self.status_counts: dict[str, int] = {n: 0 for n in STATUS_NAMES}
        self.cycles = 0
        self.t0 = 0.0
        self.t = 0.0
        self.engaged = False
        self._engaged_once: float | None = None
        self._cut_was = False
        self.halt: Halt | None = None
        self.end_reason: str | None = None
        #: the smallest margin every rule had over the session (fmin ignores a NaN margin)
        self._min_margin = np.full(len(names), np.inf)
        self._min_sent = np.full(len(names), np.inf)
        self._obstacle_margins = np.zeros(len(self._obstacles))
        self._err = np.zeros(nv)
        self.cuts = 0
        self._master_n = parts.master.n_joints
        self.master_joints = np.zeros(self._master_n)
        #: the strategy's own log columns (``Strategy.log_fields``) and their values
        self._strategy_fields = strategy_log_fields(parts.strategy)
        self._strategy_values = np.zeros(len(self._strategy_fields))
        self.buttons = 0
        self.status = RELEASED
        #: wall time of the cycles, s; of the start-up and warm-up before them, s
        self.wall_s = 0.0
        self.start_s = 0.0
        self._compute_s = 0.0
        self._critical_s = 0.0
        stations = parts.task.scene.stations if parts.task is not None else ()
        self._knockable = np.array([s.knockable for s in stations], dtype=bool)
        self._can_fall = np.zeros(len(stations), dtype=bool)
        #: the loop thread's scheduling on the real clock (hardware.priority)
        self.scheduling = "simulated time"

    # -- life cycle ---------------------------------------------------------------------
    def run(self, duration: float | None = None) -> dict[str, Any]:
        """Run until the task is finished (and the operator done), ``duration`` s of loop
        time pass, the master ends (a replay), or a halt. Returns :meth:`summary`."""
        p = self.p
        wall0 = time.perf_counter()
        if p.log is not None:
            p.log.open()
        try:
            try:
                self._start()
                self.start_s = time.perf_counter() - wall0
                wall0 += self.start_s
                self._cycles(duration)
            except Halt as h:
                self._halt(h)
            except DeviceError as exc:
                self._halt(self._monitor_reason() or Halt("driver", f"arm: {exc}"))
            except KeyboardInterrupt:
                self._halt(Halt("interrupted", "interrupted (Ctrl-C): the arm was halted"))
            except Exception as exc:
                self._halt(Halt("error", f"{type(exc).__name__}: {exc}"))
                raise
        finally:
            self.wall_s = time.perf_counter() - wall0
            self._force_off("the session ended")
            self._finish_monitor()
            summary = self.summary()
            if p.log is not None:
                p.log.close(summary)
        return summary

    def _start(self) -> None:
        p = self.p
        state = p.arm.read()
        q = np.asarray(state.q, dtype=float)
        if q.shape != (self.nv,) or not np.isfinite(q).all():
            raise Halt("driver", f"the arm reports {q.tolist()}; expected {self.nv} finite "
                       "joint positions")
        self.q_meas[:] = q
        self.q_sent[:] = q
        self.q_start[:] = q
        # compile and warm what runs every cycle (the QP path included) before the first
        # deadline
        p.guard.warm_up(q, p.settings.period)
        if p.feedback is not None:
            p.feedback.warm_up(q, p.settings.period)
        self._tip()
        if p.contact is not None and p.task is not None:
            p.contact.touching(q, p.task.standing)
        if bool(getattr(p.clock, "realtime", False)):
            self.scheduling = raise_priority("loop", p.settings.scheduling)
        # the objects built so far (the model, the compiled kernels, the parts) are never
        # garbage: keep the collector from walking them again in every full collection
        gc.collect()
        gc.freeze()
        if bool(getattr(p.clock, "realtime", False)):
            self._fresh_master()
        self.t0 = p.clock.now()

    def _fresh_master(self) -> None:
        """On the real clock, wait (at most :data:`FRESH_WAIT` s) until the master's reading
        is fresh again: a master sampled by its own thread (the Omni's servo callback)
        cannot sample while the start-up above holds the interpreter (a full garbage
        collection in a large process took over 20 ms), and the first cycle must not halt
        on the start-up's own stall. If it stays stale, the first cycle halts on it."""
        p = self.p
        limit = 0.5 * p.settings.stale_timeout
        end = time.monotonic() + FRESH_WAIT
        while True:
            try:
                ms = p.master.read()
            except DeviceError:
                return                     # the first cycle reports it
            if p.clock.now() - ms.time <= limit or time.monotonic() >= end:
                return
            time.sleep(0.001)

    def _finish_monitor(self) -> None:
        """Stop a monitor that runs apart (its own process) and take its last report."""
        finish = getattr(self.p.monitor, "finish", None)
        if finish is not None:
            with contextlib.suppress(Exception):
                finish()

    def _monitor_reason(self, wait: float = 0.2) -> Halt | None:
        """After the driver stopped on the bus (another node halted the modules): the bus
        monitor's report, if it sent one within ``wait`` s (it halts first, then reports)."""
        mon = self.p.monitor
        if mon is None:
            return None
        end = time.monotonic() + (wait if getattr(mon, "finish", None) is not None else 0.0)
        while True:
            with contextlib.suppress(DeviceError):
                mon.poll()
            if mon.unsafe_commands:
                reason = mon.violations[0].reason if mon.violations else "?"
                return Halt("monitor", f"the bus monitor saw an unsafe command and halted the "
                            f"arm on the bus: {reason}")
            if time.monotonic() >= end:
                return None
            time.sleep(0.005)

    def _check_monitor(self) -> None:
        """The monitor's reports since the last cycle; a violation or a monitor that went
        away halts the arm."""
        mon = self.p.monitor
        if mon is None:
            return
        try:
            mon.poll()
        except DeviceError as exc:
            raise Halt("monitor", str(exc)) from None
        if mon.unsafe_commands:
            reason = mon.violations[0].reason if mon.violations else "?"
            raise Halt("monitor", f"the bus monitor saw an unsafe command: {reason}")

    def _force_off(self, reason: str) -> None:
        self.force[:] = 0.0
        if self.p.feedback is not None:
            with contextlib.suppress(Exception):
                self.p.master.force_off(reason)

    def _halt(self, h: Halt) -> None:
        self._force_off(f"halt: {h.message}")
        self.halt = h
        self.end_reason = h.cause
        # the driver halts the modules itself on its own faults and may refuse to talk
        # again; the reason already recorded is the one to report
        with contextlib.suppress(Exception):
            self.p.arm.halt(h.message)
        if self.p.log is not None:
            self.p.log.event(self.t, "halt", cause=h.cause, message=h.message)

    # -- the cycles ---------------------------------------------------------------------
    def _cycles(self, duration: float | None) -> None:
        p = self.p
        s = p.settings
        period = s.period
        clock = p.clock
        realtime = bool(getattr(clock, "realtime", False))
        next_t = clock.now()
        finished_at: float | None = None
        while True:
            start = clock.now()
            c0 = time.perf_counter()
            self._cycle(period)
            self.cycles += 1
            for w in p.watchers:
                w(self)
            self._check_monitor()
            next_t += period
            # the deadline covers the whole cycle: master read to the last watcher. A cycle
            # that overran missed every period boundary it ran past (no command went out
            # in those periods); the next cycle starts at once, due at the first boundary
            # after the overrun, so the missed periods are skipped, not made up by a burst
            # of late cycles (a 30 ms stall at 100 Hz is 3 missed deadlines, not the 5 or
            # more of a burst catching up)
            late = clock.lateness(next_t) if realtime else 0.0
            missed = int(late // period) + 1 if late > 0.0 else 0
            if missed > 1:
                next_t += (missed - 1) * period
            self.timing.record(start, self._compute_s, self._critical_s,
                               time.perf_counter() - c0, missed)
            if missed and self.timing.consecutive_misses >= s.deadline_misses:
                raise Halt("deadline", f"{self.timing.consecutive_misses} missed deadlines in "
                           f"a row at {s.rate_hz:g} Hz (the loop is too slow for its rate)")
            self.t = clock.now() - self.t0
            if duration is not None and self.t >= duration:
                self.end_reason = "duration"
                return
            if getattr(p.master, "ended", False):
                self.end_reason = "master_ended"
                return
            task_done = (p.task is not None and bool(p.task.scene.stations)
                         and p.task.finished)
            operator_done = getattr(p.master, "done", False)
            if (task_done or operator_done) and not p.arm.cutting:
                if finished_at is None:
                    finished_at = self.t
                elif self.t - finished_at >= s.settle_time:
                    self.end_reason = "task_finished" if task_done else "operator_done"
                    return
            clock.sleep_until(next_t)

    def _cycle(self, dt: float) -> None:
        p = self.p
        c0 = time.perf_counter()
        t = p.clock.now()
        try:
            ms = p.master.read()
        except DeviceError as exc:      # the master failed: halt now, nothing to ask the bus
            raise Halt("master_error", f"master: {exc}") from None
        joints = ms.joints
        if joints.shape != (self._master_n,) or not np.isfinite(joints).all():
            raise Halt("bad_master", f"master reading {np.asarray(joints).tolist()} is not "
                       f"{self._master_n} finite joint angles")
        age = t - ms.time
        if not age <= p.settings.stale_timeout:
            raise Halt("stale_master", f"the master reading is {age * 1e3:.1f} ms old (limit "
                       f"{p.settings.stale_timeout * 1e3:.0f} ms): no fresh input")
        self.master_joints[:] = joints
        self.buttons = ms.buttons
        slave = self.slave
        slave.time = t
        if ms.deadman:
            if not self.engaged:
                self.engaged = True
                p.strategy.engage(ms, slave)
                p.smoother.reset(self.q_sent)
                if self._engaged_once is None:
                    self._engaged_once = t
                if p.log is not None:
                    p.log.event(t - self.t0, "engage")
            strat = p.strategy.command(ms, slave, dt)
            smooth = p.smoother.step(strat)
            cmd = self.q_cmd
            cmd[:] = smooth
            if self._engaged_once is not None and p.settings.blend_time > 0:
                w = (t - self._engaged_once) / p.settings.blend_time
                if w < 1.0:
                    cmd -= self.q_start
                    cmd *= max(w, 0.0)
                    cmd += self.q_start
            # rate limit: toward the smoothed command at most at the joints' speed limits,
            # and inside the joint range, so that a command that outruns the arm or runs
            # into a limit is followed, not refused cycle after cycle (the guard judges it)
            step, dmax = self._step, self._dmax
            np.multiply(self._vmax, dt, out=dmax)
            np.subtract(cmd, self.q_sent, out=step)
            np.clip(step, -dmax, dmax, out=step)
            np.add(self.q_sent, step, out=cmd)
            np.clip(cmd, self._lower, self._upper, out=cmd)
            q_send, verdict = p.guard.filter(self.q_sent, cmd, dt)
            self.status = verdict.status.value
        else:
            if self.engaged:
                self.engaged = False
                if p.log is not None:
                    p.log.event(t - self.t0, "release")
            strat = smooth = self.q_sent
            q_send, verdict = self.q_sent, None
            self.status = RELEASED
        self.status_counts[self.status] += 1
        self._compute_s = time.perf_counter() - c0
        state = p.arm.send(q_send, dt)
        self._critical_s = time.perf_counter() - c0
        q_prev_sent = self.q_prev
        q_prev_sent[:] = self.q_sent
        self.q_sent[:] = q_send
        q_m = np.asarray(state.q, dtype=float)
        if not np.isfinite(q_m).all():
            raise Halt("driver", f"the arm reports non-finite positions {q_m.tolist()}")
        self.q_meas[:] = q_m
        gap = self._err
        np.subtract(self.q_meas, q_prev_sent, out=gap)
        np.abs(gap, out=gap)
        err = float(gap.max()) if self.cycles else 0.0
        if err > p.settings.tracking_error:
            j = int(np.argmax(gap))
            raise Halt("tracking", f"joint {p.model.joint_names[j]} is {err:.3f} from where it "
                       f"was sent (limit {p.settings.tracking_error}): blocked arm or lagging "
                       "module")
        if verdict is not None:
            margins = verdict.margins
            if len(self._obstacles):
                np.take(margins, self._obstacles, out=self._obstacle_margins)
                slave.clearance = float(self._obstacle_margins.min())
            np.fmin(self._min_margin, margins, out=self._min_margin)
            if verdict.status is Status.ACCEPTED or verdict.status is Status.PROJECTED:
                np.fmin(self._min_sent, margins, out=self._min_sent)
        self._tip()
        if p.feedback is not None:
            self._feedback(ms, slave, strat, verdict, t, dt)
        self._task(t, ms.cut)
        for obs in p.observers:
            obs(t, self.tip)
        if p.log is not None:
            self._log_row(t, strat, smooth, verdict)

    def _feedback(self, ms: Any, slave: SlaveState, strat: np.ndarray, verdict: Any,
                  t: float, dt: float) -> None:
        """The force of this cycle, handed to the master (zero while released)."""
        p = self.p
        if self.engaged and verdict is not None:
            intervened = verdict.status is not Status.ACCEPTED
            f = p.feedback.compute(ms, slave, strat, self.q_sent, intervened, dt,
                                   None if intervened else verdict.margins)
            self.force[:] = f
        else:
            self.force[:] = 0.0
        p.master.render_force(self.force, t)
        rendered = getattr(p.master, "rendered_force", None)
        self.rendered[:] = rendered() if rendered is not None else self.force
        n = float(np.linalg.norm(self.rendered))
        if n > 0.0:
            self._force_cycles += 1
            self._force_max = max(self._force_max, n)
            self._push(n)
        else:
            self.push[:] = 0.0

    def _push(self, n: float) -> None:
        """:attr:`push`: the tip's motion for a stylus step along the rendered force (the
        feedback law's latest maps), by a finite difference of the compiled tip."""
        dq = self.p.feedback.map.arm_motion(self.rendered, self._push_dq)
        size = float(np.linalg.norm(dq))
        if not size > 1e-12:
            self.push[:] = 0.0
            return
        eps = 1e-4 / size                     # a 0.1 mrad joint step
        np.multiply(dq, eps, out=self._push_q)
        self._push_q += self.q_meas
        moved = self._tip_points.evaluate(self._push_q)[0]
        np.subtract(moved, self.tip, out=self.push)
        d = float(np.linalg.norm(self.push))
        if d > 0.0:
            self.push *= n / d

    def _tip(self) -> None:
        self.tip[:] = self._tip_points.evaluate(self.q_meas)[0]

    def _task(self, t: float, cut: bool) -> None:
        p = self.p
        rising = cut and not self._cut_was
        self._cut_was = cut
        if rising and self.engaged and not p.arm.cutting:
            p.arm.cut()
            self.cuts += 1
            if p.task is not None:
                ev = p.task.cut(t - self.t0, self.tip)
                if p.log is not None:
                    p.log.event(t - self.t0, "cut", outcome=ev.outcome,
                                station=ev.wire.station if ev.wire else None,
                                wire=ev.wire.index if ev.wire else None,
                                distance=ev.distance, tip=self.tip.tolist())
        if p.task is not None and p.contact is not None:
            # only a standing station that can fall is worth the exact contact check
            active = self._can_fall
            np.logical_and(p.task.standing, self._knockable, out=active)
            if not active.any():
                return
            for k in p.contact.touching(self.q_meas, active):
                name = p.task.scene.stations[k].name
                p.task.knock_over(k)
                if p.log is not None:
                    p.log.event(t - self.t0, "knocked_over", station=name)

    def _log_row(self, t: float, strat: np.ndarray, smooth: np.ndarray, verdict: Any) -> None:
        log = self.p.log
        assert log is not None
        r = log.row()
        nv, nm = self.nv, self._master_n
        k = 0
        r[k] = t - self.t0
        k += 1
        r[k:k + nm] = self.master_joints
        k += nm
        r[k] = self.buttons
        r[k + 1] = 1.0 if self.engaged else 0.0
        k += 2
        r[k:k + nv] = strat
        k += nv
        r[k:k + nv] = smooth
        k += nv
        r[k] = _STATUS_CODE[self.status]
        k += 1
        r[k:k + nv] = self.q_sent
        k += nv
        r[k:k + nv] = self.q_meas
        k += nv
        nr = len(self.p.guard.verdict.rule_names)
        r[k:k + nr] = verdict.margins if verdict is not None else np.nan
        k += nr
        r[k:k + 3] = self.tip
        k += 3
        r[k:k + 3] = self.rendered
        k += 3
        r[k:k + 3] = self.push
        k += 3
        r[k] = self._compute_s * 1e6
        ns = len(self._strategy_fields)
        if ns:
            self.p.strategy.log_values(self._strategy_values)
            r[k + 1:k + 1 + ns] = self._strategy_values
        log.commit()

    @staticmethod
    def log_columns(model: RobotModel, master_joints: int, rule_names: Sequence[str],
                    strategy_fields: Sequence[str] = ()) -> list[str]:
        nv = model.nv
        cols = ["t", *(f"master_j{i + 1}" for i in range(master_joints)), "buttons", "engaged",
                *(f"strategy_q{i + 1}" for i in range(nv)),
                *(f"smoothed_q{i + 1}" for i in range(nv)), "status",
                *(f"sent_q{i + 1}" for i in range(nv)),
                *(f"measured_q{i + 1}" for i in range(nv)),
                *(f"margin_{n}" for n in rule_names), "tip_x", "tip_y", "tip_z",
                "force_x", "force_y", "force_z", "push_x", "push_y", "push_z", "compute_us",
                *(f"strategy_{n}" for n in strategy_fields)]
        return cols

    # -- the result ---------------------------------------------------------------------
    @property
    def min_guard_margin(self) -> dict[str, float | None]:
        """Each rule's smallest margin over the commands judged, the refused ones included
        (None: never judged)."""
        names = self.p.guard.verdict.rule_names
        return {n: _finite_or_none(float(m)) for n, m in zip(names, self._min_margin,
                                                             strict=True)}

    @property
    def min_sent_margin(self) -> dict[str, float | None]:
        """Each rule's smallest margin over the commands sent (accepted or projected; None:
        none sent): the clearances the guard kept."""
        names = self.p.guard.verdict.rule_names
        return {n: _finite_or_none(float(m)) for n, m in zip(names, self._min_sent,
                                                             strict=True)}

    def summary(self) -> dict[str, Any]:
        p = self.p
        task = p.task.summary() if p.task is not None else {
            "wires_cut": 0, "wrong_wires_cut": 0, "stations_lost": 0, "stations": {}}
        timing = self.timing.summary(p.settings.period)
        mon = p.monitor
        out: dict[str, Any] = {
            "cycles": self.cycles,
            "duration_s": round(self.t, 6),
            "wall_s": round(self.wall_s, 3),
            "start_s": round(self.start_s, 3),
            "wires_cut": task["wires_cut"],
            "wrong_wires_cut": task["wrong_wires_cut"],
            "stations_lost": task["stations_lost"],
            "stations": task["stations"],
            "cuts": self.cuts,
            "status_counts": {k: v for k, v in self.status_counts.items() if v},
            "unsafe_commands": int(mon.unsafe_commands) if mon is not None else None,
            "commands_judged_by_monitor": int(mon.commands_judged) if mon is not None else None,
            "min_table_clearance_m": _finite_or_none(mon.min_table_clearance)
            if mon is not None else None,
            "min_self_distance_m": _finite_or_none(mon.min_self_distance)
            if mon is not None else None,
            "min_obstacle_distance_m": _finite_or_none(getattr(mon, "min_obstacle_distance",
                                                               math.inf))
            if mon is not None else None,
            "min_guard_margin": self.min_guard_margin,
            "min_sent_margin": self.min_sent_margin,
            "cycle_compute_us": timing["cycle_compute_us"],
            "cycle_critical_us": timing["cycle_critical_us"],
            "cycle_us": timing["cycle_us"],
            "period_jitter_us": timing["period_jitter_us"],
            "deadline_misses": timing["deadline_misses"],
            "rate_hz": p.settings.rate_hz,
            "scheduling": self.scheduling,
            "end": self.end_reason,
            "halt": None if self.halt is None else {"cause": self.halt.cause,
                                                   "message": self.halt.message},
            "setup": dict(p.setup),
            "feedback": None if p.feedback is None else {
                "cycles_with_force": self._force_cycles,
                "max_force_n": round(self._force_max, 6)},
        }
        return out


def _finite_or_none(x: float) -> float | None:
    return float(x) if x is not None and math.isfinite(x) else None
