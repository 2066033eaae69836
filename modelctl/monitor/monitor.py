"""``BusMonitor``: the independent second channel that listens on the CAN bus.

It reads every frame of a python-can bus, rebuilds the commanded configuration with
:class:`~modelctl.monitor.decoder.CommandDecoder`, judges each complete command with the exact
geometry of :class:`~modelctl.monitor.judge.Judge`, and on a violation broadcasts HALT
(``02 00`` on 0x100, protocol reference §4.2) and records a one-line reason. It shares the
protocol codec with the driver and nothing with the guard (no sphere model, no rules).

Two ways to run it:

- :meth:`BusMonitor.poll` drains what the bus holds now without blocking (the simulated
  loop calls it once per cycle: deterministic);
- :meth:`BusMonitor.start` / :meth:`BusMonitor.stop` (or :meth:`BusMonitor.run` with a stop
  event) in a background thread, beside a loop on a real bus (``modelctl monitor``).

Use one of the two on a monitor, not both at once (the state is not locked). The monitor
owns a bus of its own: a second python-can bus on the same channel (virtual: any number of
buses on one channel see each other's frames; SocketCAN: another socket on ``can0``).

The configuration judged: module positions (target of a step or ramp move; for a velocity
move, the last reported position advanced at the commanded velocity to the judgement time
plus ``velocity_horizon``; the reported position of a stopped module), mapped to model
joint values by ``joint_map.to_model`` when given (identity otherwise; module
``joint_ids[i]`` is model joint ``i``). The commanded speed, per module
with a new command: |step distance| / step time, the distance measured from the previous
judged target and, when its ACK has been seen, from the position the module reported on
accepting the command (the larger: the module starts from one or the other depending on
whether the step is buffered); the ramp velocity seen on the bus for a ramp move (not
judged if never seen); |velocity| for a velocity move. Commands the monitor cannot judge
(current or increment motions of an arm joint) are violations: fail safe.

A module in velocity mode keeps moving when the host falls silent (reference §9.7), so
:meth:`BusMonitor.watch` (called by :meth:`~BusMonitor.poll` and :meth:`~BusMonitor.run`)
re-judges every half ``velocity_horizon`` while one is moving: each judgement covers the
time to the next with half a horizon to spare. The motion from the previous judged
configuration to the new one is certified too (:mod:`.sweep`); after a halt or reset it
starts from the reported positions.

**The fast path** (``fast_path=True``, the default): a command need not be evaluated with
coal when the reach bound already proves it and the motion to it safe. The anchor
``q_ref`` is the last *exactly* evaluated commanded configuration, with per pair its coal
distance or a lower bound on it (``CollisionScene.lower``), and the envelope ``e`` is, per
joint, the largest ``|q_k - q_ref|`` over the commands judged since. Every configuration
``c`` with ``|c - q_ref| <= e`` per joint (the box around the anchor) has, per pair, a
distance ``>= lower_p - r_p . e`` (:func:`.collision.pair_rates`: the straight segment
from ``q_ref`` to ``c`` is monotone and no longer per joint than ``e``). A new command
``q`` widens ``e`` to cover it; when the bound of every pair then exceeds the contact
tolerance by :data:`~modelctl.monitor.collision.CULL_SLACK` (the anchor's distances taken
:data:`~modelctl.monitor.collision.COAL_RELATIVE` smaller: coal's accuracy), ``q`` is
**certified by the bound**, together with the motion to it: ``q`` and every configuration
between the previous judged command and ``q`` (each joint between its two values, the
motion model of :mod:`.sweep`) lie in the box. The staircase of one cycle's step frames
(one joint moving at a time, each monotonically) stays in it. A joint that reverses (the
next cycle steps it back) needs no re-anchoring either: the envelope keeps each joint's
largest excursion since the anchor, so the box still holds the whole motion and the bound
stays valid; it just does not shrink back (no monotone path from the anchor is assumed).
A command is **evaluated exactly** with coal (and becomes the anchor when it is free) when
the bound is inconclusive; after a halt or reset, or an exact evaluation that found contact
(no anchor then); when every joint module has had a new command since the last exact
evaluation (a completed cycle: the 5th step frame of a cycle without SYNC_MOTION; every
judgement with it); when it is the first after a start broadcast ``0F`` that ended a cycle
with certified commands (a cycle that left modules out); when a module gets its second
command since the last exact evaluation (no ``0F`` between cycles); and at the latest after
``n - 1`` certified commands in a row (``n`` modules; velocity-mode re-judgements bring no
new command). Joint limits and speeds are judged on every command. A certified command
counts in ``commands_judged``; ``certified_by_bound`` and ``exact_evaluations`` split it.

So the summary's ``min_*`` distances (and pairs) are exact coal minima over the exactly
evaluated commanded configurations: at least one per completed cycle and per ``n``
commands, and every one whose bound came near the tolerance. The ``min_*_bound_m`` values
are lower bounds over every judged command (the exact value where it was evaluated, the
certified bound elsewhere): the smallest distance of any judged command lies between the
two. ``fast_path=False`` evaluates every command with coal (the reference the fast path is
tested against).

**Bus time**: ``clock`` (default ``time.time``, python-can's timestamp clock) is the time
source for the sanity check of frame timestamps and for :meth:`~BusMonitor.poll` and
:meth:`~BusMonitor.run`; a monitor on a simulated bus whose frames carry simulated time
takes the simulation's clock.
"""

from __future__ import annotations

import collections
import inspect
import logging
import math
import operator
import threading
import time
from collections.abc import Callable, Sequence
from dataclasses import dataclass
from itertools import compress
from typing import Any, Protocol

import can
import numpy as np

from hardware.powercube import protocol as p
from modelctl.model import RobotModel
from modelctl.monitor.collision import COAL_RELATIVE, CULL_SLACK
from modelctl.monitor.decoder import CommandDecoder, Mode
from modelctl.monitor.judge import Judge
from modelctl.monitor.sweep import MotionBound
from modelctl.scene.obstacle import Box
from modelctl.seams import DeviceError

log = logging.getLogger(__name__)

#: violations kept in :attr:`BusMonitor.violations` (the count is unbounded)
MAX_VIOLATIONS = 100


class MonitorBusError(DeviceError):
    """The monitor's bus failed while listening; the monitor tried to halt the arm."""


class JointMap(Protocol):
    """Module positions (one per joint module, in ``joint_ids`` order) to model joint values."""

    def to_model(self, module_positions: np.ndarray) -> np.ndarray: ...


@dataclass(frozen=True)
class Violation:
    """One unsafe command: bus time (the frame's timestamp, s), reason, model joint values."""

    time: float
    reason: str
    configuration: tuple[float, ...]

    def as_dict(self) -> dict[str, object]:
        return {"time": self.time, "reason": self.reason,
                "configuration": list(self.configuration)}


class BusMonitor:
    """Listens on ``bus``, judges every complete command, halts on a violation.

    ``table_height`` (m, base frame; None: no table), ``obstacles`` (static boxes),
    ``joint_map`` (module → model values), ``halt_on_violation``; tolerances as in
    :class:`~modelctl.monitor.judge.Judge`; ``velocity_horizon`` (s) for velocity moves;
    ``on_violation`` is called with each :class:`Violation` (after the HALT is sent);
    ``fast_path`` (module docstring); ``clock`` the bus-time source (s, the clock of the
    frames' timestamps).
    """

    def __init__(self, bus: can.BusABC, model: RobotModel, *, joint_ids: Sequence[int],
                 table_height: float | None, obstacles: Sequence[Box] = (),
                 joint_map: JointMap | None = None, halt_on_violation: bool = True,
                 contact_tolerance: float = 0.0, limit_tolerance: float = 1e-3,
                 velocity_tolerance: float = 0.05, velocity_horizon: float = 0.05,
                 sweep: bool = True, sweep_resolution: float = 1e-4,
                 max_sweep_evaluations: int = 100,
                 on_violation: Callable[[Violation], Any] | None = None,
                 fast_path: bool = True, clock: Callable[[], float] = time.time) -> None:
        self.decoder = CommandDecoder(joint_ids)
        n = self.decoder.n
        if joint_map is None and n != model.nv:
            raise ValueError(f"{n} joint module ids {list(self.decoder.joint_ids)} but the "
                             f"model has {model.nv} joints ({', '.join(model.joint_names)}); "
                             "give one module id per joint, or a joint map")
        if not (math.isfinite(velocity_horizon) and velocity_horizon >= 0.0):
            raise ValueError(f"velocity_horizon {velocity_horizon!r} must be >= 0 s")
        self.bus = bus
        self.model = model
        self.judge = Judge(model, table_height=table_height, obstacles=obstacles,
                           contact_tolerance=contact_tolerance, limit_tolerance=limit_tolerance,
                           velocity_tolerance=velocity_tolerance)
        self.sweep = (MotionBound(self.judge.scene, tolerance=contact_tolerance,
                                  resolution=sweep_resolution,
                                  max_evaluations=max_sweep_evaluations) if sweep else None)
        self.joint_map = joint_map
        self._map_out = joint_map is not None and _takes_out(joint_map)
        self.fast_path = fast_path
        self.clock = clock
        self.halt_on_violation = halt_on_violation
        self.velocity_horizon = velocity_horizon
        self.on_violation = on_violation
        arb, data = p.encode_broadcast(p.Cmd.HALT, dlc=2)
        self._halt_msg = can.Message(arbitration_id=arb, data=data, is_extended_id=False)
        self._x = np.zeros(n)
        self._ref = np.zeros(n)
        self._modules = range(n)
        self._speed = [math.nan] * n
        self._nans = [math.nan] * n
        self._q_model = np.zeros(model.nv)
        self._q: np.ndarray = self._q_model
        self._qs: list[float] = []
        self._q_stale = False
        self._q_judged = np.zeros(model.nv)
        self._q_measured = np.zeros(model.nv)
        self._fresh: list[int] = []
        self._q_prev = np.zeros(model.nv)
        self._d_prev = np.zeros(3)
        self._d_new = np.zeros(3)
        self._prev: list[float] = []
        self._prev_d = [math.inf] * 3
        self._prev_epoch: tuple[int, int] | None = None
        self._last_judged = -math.inf
        # the fast path: anchor, its per-pair lower bounds, the envelope (module docstring)
        scene = self.judge.scene
        pairs = scene.pair_count
        self._anchored = False
        nv = model.nv
        self._zeros = [0.0] * nv
        self._q_ref = [0.0] * nv
        self._d_ref = [math.inf] * 3
        self._env = [0.0] * nv
        self._env_new = [0.0] * nv
        self._bound = [math.inf] * 3
        self._threshold = contact_tolerance + CULL_SLACK
        # per category, the largest rate of its pairs per joint (0 without pairs)
        self._coarse = [scene.rates[s.start:s.start + len(s.names)].max(axis=0).tolist()
                        if s.names else [0.0] * nv for s in scene.categories]
        self._lower_ref = np.zeros(pairs)
        self._lower_new = np.zeros(pairs)
        self._env_arr = np.zeros(nv)
        self._change = np.zeros(pairs)
        self._bound_arr = np.zeros(3)
        self._since_exact = 0
        self._starts_seen = 0
        self._no_module = [False] * n
        self._new_since_exact = [False] * n
        self._new_count = 0
        #: commands evaluated with coal, and those certified by the reach bound instead
        self.exact_evaluations = 0
        self.certified_by_bound = 0
        #: per category (table, obstacle, self), a lower bound on the distance of every
        #: judged command (m)
        self.min_bound = [math.inf] * 3
        #: exact evaluations spent certifying the motion between judged commands
        self.sweep_evaluations = 0
        #: judged configurations, unsafe ones, configurations with an unknown joint
        self.commands_judged = 0
        self.unsafe_commands = 0
        self.incomplete = 0
        self.halts_sent = 0
        self.halt_failures = 0
        self.violations: collections.deque[Violation] = collections.deque(maxlen=MAX_VIOLATIONS)
        self.min_table_clearance = math.inf
        self.min_table_pair = ""
        self.min_self_distance = math.inf
        self.min_self_pair = ""
        self.min_obstacle_distance = math.inf
        self.min_obstacle_pair = ""
        self._thread: threading.Thread | None = None
        self._stop = threading.Event()
        self.error: BaseException | None = None

    # -- counters --------------------------------------------------------------------------

    @property
    def frames(self) -> int:
        """Frames received."""
        return self.decoder.frames

    def summary(self) -> dict[str, object]:
        """Counters and minimum distances (JSON-ready; inf becomes None)."""
        def num(v: float) -> float | None:
            return v if math.isfinite(v) else None

        d = self.decoder
        return {
            "frames": d.frames, "commands": d.commands, "commands_judged": self.commands_judged,
            "unsafe_commands": self.unsafe_commands, "incomplete": self.incomplete,
            "ignored_while_halted": d.ignored_while_halted, "halts_sent": self.halts_sent,
            "halt_failures": self.halt_failures, "sweep_evaluations": self.sweep_evaluations,
            "exact_evaluations": self.exact_evaluations,
            "certified_by_bound": self.certified_by_bound,
            "halts_seen": d.halts, "resets_seen": d.resets,
            "start_broadcasts": d.starts, "foreign_frames": d.foreign,
            "malformed_frames": d.malformed,
            "min_table_clearance_m": num(self.min_table_clearance),
            "min_table_pair": self.min_table_pair,
            "min_self_distance_m": num(self.min_self_distance),
            "min_self_pair": self.min_self_pair,
            "min_obstacle_distance_m": num(self.min_obstacle_distance),
            "min_obstacle_pair": self.min_obstacle_pair,
            "min_table_clearance_bound_m": num(self.min_bound[0]),
            "min_obstacle_distance_bound_m": num(self.min_bound[1]),
            "min_self_distance_bound_m": num(self.min_bound[2]),
            "violations": [v.as_dict() for v in self.violations],
        }

    # -- frames ----------------------------------------------------------------------------

    def handle(self, msg: can.Message) -> None:
        """Take one received frame; judge when it completes a command. Bus time is the
        frame's timestamp (python-can: seconds since the epoch; a simulated bus: simulated
        time), or ``clock()`` when the frame's timestamp is more than 1 s away from it."""
        if msg.is_error_frame or msg.is_remote_frame or msg.is_extended_id:
            return
        t = msg.timestamp
        local = self.clock()
        if not abs(t - local) < 1.0:
            t = local  # an interface whose timestamps are not python-can's epoch clock
        if self.decoder.decode(msg.arbitration_id, msg.data, t):
            self._judge(t)

    def poll(self, now: float | None = None) -> int:
        """Handle every frame the bus holds now, without blocking, then :meth:`watch` at
        ``now`` (bus time, default ``clock()``); returns how many frames were handled. A
        bus with ``recv_all`` (loopcan, the lockstep wire) hands them over in one call."""
        count = 0
        recv_all = getattr(self.bus, "recv_all", None)
        if recv_all is not None:
            for msg in recv_all(0.0):
                self.handle(msg)
                count += 1
        else:
            recv = self.bus.recv
            while True:
                msg = recv(0.0)
                if msg is None:
                    break
                self.handle(msg)
                count += 1
        self.watch(self.clock() if now is None else now)
        return count

    def watch(self, now: float) -> None:
        """Modules in velocity mode keep moving without new frames (reference §9.7): judge
        where they are at bus time ``now`` + ``velocity_horizon``, every half horizon."""
        d = self.decoder
        moving = False
        for i in range(d.n):
            if d.mode[i] is Mode.VELOCITY and d.velocity[i] != 0.0:
                moving = True
                break
        if moving and now - self._last_judged >= 0.5 * self.velocity_horizon:
            self._judge(now)

    def run(self, stop: threading.Event, timeout: float = 0.05) -> None:
        """Handle frames until ``stop`` is set (blocking receive, ``timeout`` s each). A
        failing bus ends it with :class:`MonitorBusError` after an attempt to halt: a
        monitor that cannot listen must not let the arm run unwatched."""
        recv = self.bus.recv
        if self.velocity_horizon > 0:
            timeout = min(timeout, 0.5 * self.velocity_horizon)
        while not stop.is_set():
            try:
                msg = recv(timeout)
            except (can.CanError, OSError) as exc:
                self._halt()
                raise MonitorBusError(f"bus monitor: receiving failed ({exc}); the arm was "
                                      "sent HALT; check the adapter and restart the monitor"
                                      ) from None
            if msg is not None:
                self.handle(msg)
            self.watch(self.clock())

    def start(self) -> BusMonitor:
        """Run :meth:`run` in a background (daemon) thread."""
        if self._thread is None:
            self._stop.clear()
            self._thread = threading.Thread(target=self._run_thread, name="bus-monitor",
                                            daemon=True)
            self._thread.start()
        return self

    def _run_thread(self) -> None:
        try:
            self.run(self._stop)
        except BaseException as exc:  # reported by stop(); the monitor halts the arm first
            self.error = exc
            log.exception("bus monitor stopped on an error")
            self._halt()

    def stop(self) -> None:
        """Stop the background thread (the bus stays open: the caller owns it)."""
        self._stop.set()
        if self._thread is not None:
            self._thread.join(timeout=2.0)
            self._thread = None

    # -- judging ---------------------------------------------------------------------------

    def _to_model(self, module: np.ndarray, out: np.ndarray) -> np.ndarray:
        jm = self.joint_map
        if jm is None:
            return module
        if self._map_out:
            return jm.to_model(module, out=out)  # type: ignore[call-arg]
        return jm.to_model(module)

    def _configuration(self, t: float) -> bool:
        """Fill the model joint values at bus time ``t`` (``self._qs``, a list; the array
        ``self._q`` only with a joint map, else by :meth:`_q_array`), the fresh modules
        (``self._fresh``) and their commanded speeds; False if a joint is unknown."""
        d = self.decoder
        is_fresh, mode = d.fresh, d.mode
        fresh = self._fresh
        fresh[:] = compress(self._modules, is_fresh)
        pos = d.positions(t, self.velocity_horizon)
        if pos is None:
            return False
        jm = self.joint_map
        if jm is None:
            self._qs = pos[:]
            self._q_stale = True
        else:
            x = self._x
            x[:] = pos
            q = self._q = self._to_model(x, self._q_model)
            self._qs = q.tolist()
            self._q_stale = False
        speed = self._speed
        speed[:] = self._nans
        if not fresh:
            return True
        judged, measured, ack = d.judged, d.measured, d.ack_fresh
        qj = qm = qs = pos
        for i in fresh:
            m = mode[i]
            if m is Mode.STEP:
                if qs is pos and jm is not None:
                    # model distances: the references mapped like the configuration
                    n = d.n
                    ref = self._ref
                    ref[:] = [judged[k] if judged[k] == judged[k] else pos[k]
                              for k in range(n)]
                    qj = self._to_model(ref, self._q_judged).tolist()
                    ref[:] = [measured[k] if ack[k] and measured[k] == measured[k] else pos[k]
                              for k in range(n)]
                    qm = self._to_model(ref, self._q_measured).tolist()
                    qs = self._qs
                v = qs[i]
                if jm is None:  # the references themselves (NaN: unknown, no distance)
                    a = judged[i]
                    b = measured[i] if ack[i] else math.nan
                    dist = max(abs(v - a) if a == a else 0.0, abs(v - b) if b == b else 0.0)
                else:
                    dist = max(abs(v - qj[i]), abs(v - qm[i]))
                st = d.step_time[i]
                speed[i] = dist / st if st > 0 else math.inf
            elif m is Mode.RAMP:
                speed[i] = abs(d.ramp_vel[i])
            elif m is Mode.VELOCITY:
                speed[i] = abs(d.velocity[i])
        return True

    def _judge(self, t: float) -> None:
        d = self.decoder
        self._last_judged = t
        known = self._configuration(t)
        reasons: list[str] = [
            f"module {d.joint_ids[i]}: motion 0x{d.motion[i]:02X} (current/increment) "
            "cannot be judged" for i in self._fresh if d.mode[i] is Mode.UNJUDGEABLE]
        if not known:
            self.incomplete += 1
            if reasons:
                d.mark_judged()
                self._violation(t, reasons, ())
            return
        qs = self._qs
        self.commands_judged += 1
        judge = self.judge
        finite = judge.limits(qs, self._speed)
        epoch = (d.halts, d.resets)
        certified = (finite and self._anchored and self._prev_epoch == epoch
                     and self._certify(qs))
        if certified and not self._exact_due():
            self._certified(qs, epoch)
            r = judge.result
        else:
            r = self._exact(self._q_array(), finite, certified, epoch, reasons)
        d.mark_judged(self._fresh)
        if r.safe and not reasons:
            return
        self._violation(t, [*r.reasons, *reasons], tuple(qs))

    def _q_array(self) -> np.ndarray:
        """The model joint values of the command being judged as an array (reused)."""
        if self._q_stale:
            self._x[:] = self._qs
            self._q = self._x
            self._q_stale = False
        return self._q

    def _certify(self, qs: list[float]) -> bool:
        """The reach bound from the anchor over the envelope widened to ``qs`` (into
        ``self._env_new``; per category into ``self._bound``); True if every pair's bound
        is above the contact tolerance. First per category with the largest rate of its
        pairs per joint (a few floats, in Python); where that is not enough, per pair."""
        new = self._env_new
        new[:] = map(max, self._env, map(abs, map(operator.sub, qs, self._q_ref)))
        bound, d_ref, thr = self._bound, self._d_ref, self._threshold
        rt, ro, rs = self._coarse
        mul = operator.mul
        bound[0] = b0 = d_ref[0] - sum(map(mul, rt, new))
        bound[1] = b1 = d_ref[1] - sum(map(mul, ro, new))
        bound[2] = b2 = d_ref[2] - sum(map(mul, rs, new))
        if b0 > thr and b1 > thr and b2 > thr:
            return True
        env_new = self._env_arr
        env_new[:] = new
        change = self._change
        scene = self.judge.scene
        np.dot(scene.rates, env_new, out=change)
        np.subtract(self._lower_ref, change, out=change)
        bound[:] = scene.reduce(change, np.minimum, math.inf, self._bound_arr).tolist()
        return bound[0] > thr and bound[1] > thr and bound[2] > thr

    def _exact_due(self) -> bool:
        """An exact evaluation is due regardless of the bound (module docstring)."""
        if self._since_exact + 1 >= self.decoder.n:
            return True
        if self._since_exact and self.decoder.starts != self._starts_seen:
            return True  # a cycle ended (0F) after commands certified since the last one
        new, fresh = self._new_since_exact, self._fresh
        for i in fresh:
            if new[i]:
                return True  # a second command since: a cycle that left a module out
        # every module has a new command: a completed cycle
        return self._new_count + len(fresh) >= len(new)

    def _certified(self, qs: list[float], epoch: tuple[int, int]) -> None:
        """``q`` and the motion to it are certified by the bound (``self._bound``)."""
        self.certified_by_bound += 1
        self._since_exact += 1
        self._starts_seen = self.decoder.starts
        new = self._new_since_exact
        for i in self._fresh:
            new[i] = True
        self._new_count += len(self._fresh)  # none of them was new (_exact_due)
        self._env, self._env_new = self._env_new, self._env
        # the previous judged command, as lists (arrays only when the sweep needs them)
        self._prev = qs
        b = self._bound
        self._prev_d[:] = b
        self._prev_epoch = epoch
        low = self.min_bound
        low[:] = map(min, low, b)

    def _exact(self, q: np.ndarray, finite: bool, certified: bool, epoch: tuple[int, int],
               reasons: list[str]) -> Any:
        """Evaluate ``q`` with coal, certify the motion to it, re-anchor; returns the
        :class:`~modelctl.monitor.judge.Judgement`."""
        judge = self.judge
        r = judge.result
        self._since_exact = 0
        self._new_since_exact[:] = self._no_module
        self._new_count = 0
        self._starts_seen = self.decoder.starts
        self._anchored = False
        if not finite:
            return r
        judge.geometry(q)
        self.exact_evaluations += 1
        d_new = [r.table_clearance, r.obstacle_distance, r.self_distance]
        tol = judge.contact_tolerance
        free = min(d_new) > tol
        if free and self.fast_path:
            # the anchor's per-pair lower bounds, less coal's relative accuracy; taken
            # before the sweep moves the scene
            lower, low = judge.scene.lower, self._lower_new
            np.abs(lower, out=low)
            low *= -COAL_RELATIVE
            low += lower
        # the motion to q: certified by the bound already, or by the motion bound
        if free and not certified and self.sweep is not None:
            start = self._start()
            if start is not None:
                self._d_new[:] = d_new
                sr = self.sweep.check(start, self._d_prev, q, self._d_new)
                self.sweep_evaluations += sr.evaluations
                if not sr.safe:
                    reasons.append(sr.reason)
        self._prev = self._qs
        self._prev_d[:] = d_new
        self._prev_epoch = epoch
        if free and self.fast_path and not reasons:
            self._anchored = True
            self._q_ref[:] = self._qs
            self._d_ref[:] = [v - COAL_RELATIVE * v if v < math.inf else v for v in d_new]
            self._lower_ref, self._lower_new = self._lower_new, self._lower_ref
            self._env[:] = self._zeros
        low = self.min_bound
        low[:] = map(min, low, d_new)
        if r.table_clearance < self.min_table_clearance:
            self.min_table_clearance, self.min_table_pair = r.table_clearance, r.table_pair
        if r.self_distance < self.min_self_distance:
            self.min_self_distance, self.min_self_pair = r.self_distance, r.self_pair
        if r.obstacle_distance < self.min_obstacle_distance:
            self.min_obstacle_distance, self.min_obstacle_pair = (r.obstacle_distance,
                                                                  r.obstacle_pair)
        return r

    def _start(self) -> np.ndarray | None:
        """Where the motion to the new command starts: the previous judged configuration,
        or after a halt or reset the reported positions (None if one is unknown)."""
        d = self.decoder
        if self._prev_epoch == (d.halts, d.resets):
            self._q_prev[:] = self._prev
            self._d_prev[:] = self._prev_d
            return self._q_prev
        m = np.array(d.measured)
        if not np.isfinite(m).all() or self.sweep is None:
            return None
        start = self.joint_map.to_model(m) if self.joint_map is not None else m
        self.sweep.minima(start, self._d_prev)
        self.sweep_evaluations += 1
        if (self._d_prev <= self.judge.contact_tolerance).any():
            return None  # it stands in contact already (reported when it was commanded)
        return start

    def _violation(self, t: float, reasons: list[str], q: tuple[float, ...]) -> None:
        self.unsafe_commands += 1
        if self.halt_on_violation:
            self._halt()
        v = Violation(float(t), "; ".join(reasons), q)
        self.violations.append(v)
        log.warning("bus monitor: unsafe command at t=%.4f: %s", v.time, v.reason)
        if self.on_violation is not None:
            self.on_violation(v)

    def halt(self) -> None:
        """Broadcast HALT now (the watchdog of a monitor in its own process uses it when the
        loop goes silent or away); failures are counted, never raised."""
        self._halt()

    def _halt(self) -> None:
        try:
            self.bus.send(self._halt_msg)
        except (can.CanError, OSError) as exc:
            self.halt_failures += 1
            log.error("bus monitor: sending HALT failed: %s", exc)
            return
        self.halts_sent += 1
        self.decoder.halt_all()


def _takes_out(joint_map: JointMap) -> bool:
    """Whether ``joint_map.to_model`` takes an ``out`` array (hardware.jointmap does)."""
    try:
        return "out" in inspect.signature(joint_map.to_model).parameters
    except (TypeError, ValueError):
        return False
