"""The simulated modules as one CAN node: frames in, replies out; no bus, no thread, no lock.

:class:`SimNode` answers requests to ``0x0E0+id`` / ``0x0C0+id`` with replies on
``0x0A0+id`` and obeys broadcasts on 0x100, exactly as the protocol reference describes,
for a set of :class:`~.module.SimModule`. It is driven from outside, with the time given
on every call, so that three front ends share it:

- :class:`~.threaded.SimulatedArm`: its own python-can bus and thread (real time; any
  python-can interface, e.g. SocketCAN ``vcan0``);
- :class:`~.lockstep.LockstepWire`: in the caller's thread on simulated time (a session in
  simulated time: every frame answered as it is sent, deterministic);
- :mod:`hardware.loopcan.wire`: a CAN wire between processes on loopback (real time, with
  the wire time of every frame at the bit rate).

Replies are scheduled, not sent: :meth:`SimNode.receive` queues each reply at the time it
is due (the request's time, plus the modules' reply ``latency``, plus an injected delay),
in order per module (a reply never overtakes an earlier one of the same module), and the
front end takes them with :meth:`SimNode.pop_due`. Two clocks may be given: ``now`` moves
the modules' dynamics, ``at`` the reply schedule (the threaded front end keeps its reply
delays on the wall clock while the dynamics may follow a simulation clock).

Fault injection: dropped, rewritten or late replies, a module that stops answering, a
module that enters an error state, CAN error frames, power cycles.
"""

from __future__ import annotations

import collections
import heapq
import itertools
import math
from collections.abc import Iterable
from dataclasses import dataclass

from .. import protocol as p
from ..errors import PowerCubeError
from .module import ModuleSpec, SimModule, thesis_arm_specs

#: arbitration id of the CAN error frames the simulator emits (fault injection)
ERROR_FRAME_ID = 0x004
_DISABLE_ACK = int(p.Config.DISABLE_ACK)


@dataclass
class _Faults:
    drop: int = 0
    rewrite: tuple[bytes, bytes] | None = None  # (reply prefix, replacement), test-defined
    delay: float = 0.0
    delay_count: int | None = None
    silent: bool = False


@dataclass(frozen=True)
class ModuleSnapshot:
    """A consistent copy of one simulated module's state, for tests and displays."""

    module_id: int
    position: float
    velocity: float
    state: p.State
    mode: str
    act_config: int
    #: the link's angle in the model's coordinates (``ModuleSpec.direction``/``zero_offset``)
    link_position: float = 0.0


@dataclass(frozen=True, slots=True)
class Outgoing:
    """A frame the node puts on the bus: a reply, or an error frame (fault injection)."""

    arbitration_id: int
    data: bytes
    is_error_frame: bool = False


class SimNode:
    """Simulated PowerCube modules as one bus node (see the module docstring).

    ``latency``: how long a module takes from the end of a request on the wire to the start
    of its reply, s (0: at once). ``log_frames`` bounds :attr:`received`.
    """

    def __init__(self, specs: Iterable[ModuleSpec] | None = None, now: float = 0.0, *,
                 latency: float = 0.0, log_frames: int = 10_000) -> None:
        specs = list(specs) if specs is not None else thesis_arm_specs()
        ids = [s.module_id for s in specs]
        if len(set(ids)) != len(ids):
            raise PowerCubeError(f"simulated module ids {ids} contain duplicates")
        for i in ids:
            p.check_module_id(i)
        if not (math.isfinite(latency) and latency >= 0.0):
            raise PowerCubeError(f"reply latency {latency!r} s must be >= 0")
        self.latency = float(latency)
        self.modules: dict[int, SimModule] = {s.module_id: SimModule(s, now) for s in specs}
        self._module_list = tuple(self.modules.values())
        self._faults: dict[int, _Faults] = {i: _Faults() for i in ids}
        self._due: list[tuple[float, int, Outgoing]] = []
        #: replies due at once while nothing is scheduled later: in order, no heap
        self._now: collections.deque[tuple[float, Outgoing]] = collections.deque()
        self._seq = itertools.count()
        self._last_due: dict[int, float] = {}
        #: Received frames (arbitration id, data), newest last, bounded.
        self.received: collections.deque[tuple[int, bytes]] = collections.deque(maxlen=log_frames)
        self.replies_sent = 0
        self.replies_dropped = 0
        self.frames_handled = 0
        self.error_frames = 0

    # -- frames ----------------------------------------------------------------------------

    def receive(self, arbitration_id: int, data: bytes | bytearray, now: float,
                at: float | None = None, *, is_error_frame: bool = False,
                is_remote_frame: bool = False, is_extended_id: bool = False) -> bool:
        """Take one frame seen on the bus at time ``now`` (dynamics) / ``at`` (the reply
        schedule; default ``now``). Returns True when it was addressed to this node."""
        if is_error_frame or is_remote_frame or is_extended_id:
            return False
        arb = arbitration_id
        if arb == p.ID_ALL:
            payload = bytes(data)
            self.received.append((arb, payload))
            for m in self._module_list:
                m.handle_broadcast(payload, now)
        else:
            base = arb & p.ID_BASE_MASK
            module = self.modules.get(arb - base) if base in (p.ID_PUT, p.ID_GET) else None
            if module is None:
                return False
            payload = bytes(data)
            self.received.append((arb, payload))
            reply = module.handle(payload, now)
            if reply is not None and not module.act_config & _DISABLE_ACK:
                self._schedule_reply(module.id, reply, now if at is None else at)
        self.frames_handled += 1
        return True

    def _schedule_reply(self, module: int, data: bytes, at: float) -> None:
        f = self._faults[module]
        if f.silent:
            self.replies_dropped += 1
            return
        if f.drop > 0:
            f.drop -= 1
            self.replies_dropped += 1
            return
        if f.rewrite is not None and data.startswith(f.rewrite[0]):
            data = f.rewrite[1]
        due = at + self.latency
        if f.delay > 0 and (f.delay_count is None or f.delay_count > 0):
            if f.delay_count is not None:
                f.delay_count -= 1
            due += f.delay
        # a module answers in order: a reply never overtakes a delayed earlier one
        due = max(due, self._last_due.get(module, -math.inf))
        self._last_due[module] = due
        out = Outgoing(p.ID_ACK + module, data)
        if due <= at and not self._due:
            self._now.append((due, out))  # due at once, nothing waiting: no heap needed
            return
        heapq.heappush(self._due, (due, next(self._seq), out))

    @property
    def next_due(self) -> float:
        """When the next queued frame is due (inf: none queued)."""
        if self._now:
            return self._now[0][0]
        return self._due[0][0] if self._due else math.inf

    def pop_due(self, at: float) -> Outgoing | None:
        """The next frame due at or before ``at`` (schedule time), or None."""
        if self._now and self._now[0][0] <= at:
            self.replies_sent += 1
            return self._now.popleft()[1]
        if self._due and self._due[0][0] <= at:
            out = heapq.heappop(self._due)[2]
            if not out.is_error_frame:
                self.replies_sent += 1
            return out
        return None

    def advance(self, now: float) -> None:
        """Move every module's dynamics to ``now``."""
        for m in self._module_list:
            m.advance(now)

    # -- inspection ------------------------------------------------------------------------

    def snapshot(self, module: int, now: float) -> ModuleSnapshot:
        """Consistent copy of a module's state, advanced to ``now``."""
        m = self.modules[module]
        m.advance(now)
        return ModuleSnapshot(m.id, m.x, m.v, p.State(int(m.word)), m.mode, m.act_config,
                              m.link_position())

    def all_halted(self) -> bool:
        """Every module has HALT set."""
        return all(m.word & p.State.HALT for m in self._module_list)

    def forbidden_frames(self) -> list[tuple[int, bytes]]:
        """Frames the driver must never send in normal operation (save-to-flash, DEF_*
        writes, baud change; reference §9.6) that the modules received."""
        return [(m.id, f) for m in self._module_list for f in m.forbidden]

    # -- fault injection -------------------------------------------------------------------

    def rewrite_replies(self, module: int, prefix: bytes, replacement: bytes | None) -> None:
        """Every reply of ``module`` starting with ``prefix`` is replaced by ``replacement``
        (None: stop). For replies a test defines, e.g. a firmware that answers a SET
        without the 0x64 byte."""
        self._faults[module].rewrite = None if replacement is None else (
            bytes(prefix), bytes(replacement))

    def drop_replies(self, module: int, count: int = 1) -> None:
        """Do not send the next ``count`` replies of ``module``."""
        self._faults[module].drop = count

    def delay_replies(self, module: int, delay: float, count: int | None = None) -> None:
        """Send ``module``'s replies ``delay`` s late (the next ``count``, or all)."""
        self._faults[module].delay = delay
        self._faults[module].delay_count = count

    def silence(self, module: int, silent: bool = True) -> None:
        """``module`` stops answering (it still obeys commands and broadcasts)."""
        self._faults[module].silent = silent

    def inject_error(self, module: int, now: float, bits: int = int(p.State.TOW_ERROR)
                     ) -> None:
        """``module`` enters an error state (ERROR|HALT|``bits``; power bits add
        POWERFAULT) and stops; it latches until RESET (or a power cycle)."""
        m = self.modules[module]
        m.advance(now)
        m.inject_fault(bits)

    def error_frames_now(self, at: float, count: int = 1) -> None:
        """Queue ``count`` CAN error frames, due at ``at``."""
        for _ in range(count):
            heapq.heappush(self._due, (at, next(self._seq),
                                       Outgoing(ERROR_FRAME_ID, bytes(8), is_error_frame=True)))
            self.error_frames += 1

    def power_cycle(self, now: float, module: int | None = None) -> None:
        """Switch one module (or all) off and on: clears every fault, loses HOME."""
        for m in self._module_list:
            if module is None or m.id == module:
                m.power_cycle(now)

    def clear_faults(self) -> None:
        """Remove all injected reply faults (module error states stay latched)."""
        for f in self._faults.values():
            f.drop, f.delay, f.delay_count, f.silent = 0, 0.0, None, False
            f.rewrite = None
