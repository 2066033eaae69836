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
"""

from __future__ import annotations

import collections
import logging
import math
import threading
import time
from collections.abc import Callable, Sequence
from dataclasses import dataclass
from typing import Any, Protocol

import can
import numpy as np

from hardware.powercube import protocol as p
from modelctl.model import RobotModel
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
    ``on_violation`` is called with each :class:`Violation` (after the HALT is sent).
    """

    def __init__(self, bus: can.BusABC, model: RobotModel, *, joint_ids: Sequence[int],
                 table_height: float | None, obstacles: Sequence[Box] = (),
                 joint_map: JointMap | None = None, halt_on_violation: bool = True,
                 contact_tolerance: float = 0.0, limit_tolerance: float = 1e-3,
                 velocity_tolerance: float = 0.05, velocity_horizon: float = 0.05,
                 sweep: bool = True, sweep_resolution: float = 1e-4,
                 max_sweep_evaluations: int = 100,
                 on_violation: Callable[[Violation], Any] | None = None) -> None:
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
        self.halt_on_violation = halt_on_violation
        self.velocity_horizon = velocity_horizon
        self.on_violation = on_violation
        arb, data = p.encode_broadcast(p.Cmd.HALT, dlc=2)
        self._halt_msg = can.Message(arbitration_id=arb, data=data, is_extended_id=False)
        self._x = np.zeros(n)
        self._ref = np.zeros(n)
        self._speed = np.full(n, np.nan)
        self._delta = np.zeros(n)
        self._q_prev = np.zeros(model.nv)
        self._d_prev = np.zeros(3)
        self._d_new = np.zeros(3)
        self._prev_epoch: tuple[int, int] | None = None
        self._last_judged = -math.inf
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
            "halts_seen": d.halts, "resets_seen": d.resets,
            "start_broadcasts": d.starts, "foreign_frames": d.foreign,
            "malformed_frames": d.malformed,
            "min_table_clearance_m": num(self.min_table_clearance),
            "min_table_pair": self.min_table_pair,
            "min_self_distance_m": num(self.min_self_distance),
            "min_self_pair": self.min_self_pair,
            "min_obstacle_distance_m": num(self.min_obstacle_distance),
            "min_obstacle_pair": self.min_obstacle_pair,
            "violations": [v.as_dict() for v in self.violations],
        }

    # -- frames ----------------------------------------------------------------------------

    def handle(self, msg: can.Message) -> None:
        """Take one received frame; judge when it completes a command. Bus time is the
        frame's timestamp (python-can: seconds since the epoch), or the local clock when
        the interface's timestamps are more than 1 s away from it."""
        if msg.is_error_frame or msg.is_remote_frame or msg.is_extended_id:
            return
        t = msg.timestamp
        local = time.time()
        if not abs(t - local) < 1.0:
            t = local  # an interface whose timestamps are not python-can's epoch clock
        if self.decoder.decode(msg.arbitration_id, msg.data, t):
            self._judge(t)

    def poll(self, now: float | None = None) -> int:
        """Handle every frame the bus holds now, without blocking, then :meth:`watch` at
        ``now`` (bus time, default ``time.time()``, python-can's timestamp clock); returns
        how many frames were handled."""
        recv = self.bus.recv
        count = 0
        while True:
            msg = recv(0.0)
            if msg is None:
                break
            self.handle(msg)
            count += 1
        self.watch(time.time() if now is None else now)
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
            self.watch(time.time())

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

    def _configuration(self, t: float) -> bool:
        """Fill the module positions at bus time ``t`` and the commanded speeds; False if
        a joint is unknown."""
        d = self.decoder
        x, ref, speed = self._x, self._ref, self._speed
        h = self.velocity_horizon
        for i in range(d.n):
            pos = d.position(i, t, h)
            if pos != pos:
                return False
            x[i] = pos
        speed.fill(np.nan)
        if not any(d.fresh):
            return True
        jm = self.joint_map
        q = jm.to_model(x) if jm is not None else x
        # distance from the previous judged target, then from the accepting position
        for reference in (d.judged, d.measured):
            for i in range(d.n):
                r = reference[i]
                if reference is d.measured and not d.ack_fresh[i]:
                    r = math.nan
                ref[i] = r if r == r else x[i]
            qr = jm.to_model(ref) if jm is not None else ref
            np.subtract(q, qr, out=self._delta)
            np.abs(self._delta, out=self._delta)
            for i in range(d.n):
                if not d.fresh[i]:
                    continue
                mode = d.mode[i]
                if mode is Mode.STEP:
                    v = self._delta[i] / d.step_time[i] if d.step_time[i] > 0 else math.inf
                elif mode is Mode.RAMP:
                    v = abs(d.ramp_vel[i])
                elif mode is Mode.VELOCITY:
                    v = abs(d.velocity[i])
                else:
                    continue
                s = speed[i]
                if not s >= v:  # NaN or smaller
                    speed[i] = v
        return True

    def _judge(self, t: float) -> None:
        d = self.decoder
        unjudgeable = [d.joint_ids[i] for i in range(d.n)
                       if d.fresh[i] and d.mode[i] is Mode.UNJUDGEABLE]
        reasons: list[str] = [
            f"module {j}: motion 0x{d.motion[d.joint_ids.index(j)]:02X} (current/increment) "
            "cannot be judged" for j in unjudgeable]
        self._last_judged = t
        if not self._configuration(t):
            self.incomplete += 1
            if reasons:
                d.mark_judged()
                self._violation(t, reasons, ())
            return
        q = self.joint_map.to_model(self._x) if self.joint_map is not None else self._x
        self.commands_judged += 1
        r = self.judge.judge(q, self._speed)
        d.mark_judged()
        self._d_new[:] = (r.table_clearance, r.obstacle_distance, r.self_distance)
        tol = self.judge.contact_tolerance
        if self.sweep is not None and (self._d_new > tol).all():
            start = self._start()
            if start is not None:
                sr = self.sweep.check(start, self._d_prev, q, self._d_new)
                self.sweep_evaluations += sr.evaluations
                if not sr.safe:
                    reasons.append(sr.reason)
        self._q_prev[:] = q
        self._d_prev[:] = self._d_new
        self._prev_epoch = (d.halts, d.resets)
        if r.table_clearance < self.min_table_clearance:
            self.min_table_clearance, self.min_table_pair = r.table_clearance, r.table_pair
        if r.self_distance < self.min_self_distance:
            self.min_self_distance, self.min_self_pair = r.self_distance, r.self_pair
        if r.obstacle_distance < self.min_obstacle_distance:
            self.min_obstacle_distance, self.min_obstacle_pair = (r.obstacle_distance,
                                                                  r.obstacle_pair)
        if r.safe and not reasons:
            return
        self._violation(t, [*r.reasons, *reasons], tuple(float(a) for a in q))

    def _start(self) -> np.ndarray | None:
        """Where the motion to the new command starts: the previous judged configuration,
        or after a halt or reset the reported positions (None if one is unknown)."""
        d = self.decoder
        if self._prev_epoch == (d.halts, d.resets):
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

    def _halt(self) -> None:
        try:
            self.bus.send(self._halt_msg)
        except (can.CanError, OSError) as exc:
            self.halt_failures += 1
            log.error("bus monitor: sending HALT failed: %s", exc)
            return
        self.halts_sent += 1
        self.decoder.halt_all()
