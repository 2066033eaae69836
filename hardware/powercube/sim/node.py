"""The simulated arm as a node on a python-can bus: its own ``can.Bus``, its own thread.

:class:`SimulatedArm` answers requests to ``0x0E0+id`` / ``0x0C0+id`` on ``0x0A0+id`` and
obeys broadcasts on 0x100, exactly as the protocol reference describes, for a set of
:class:`~.module.SimModule`. It runs on python-can's ``virtual`` interface (in-process) or on
any real interface such as SocketCAN ``vcan0``. Fault injection: dropped replies, late
replies, a module that stops answering, a module that enters an error state, CAN error
frames.

The dynamics use ``clock`` (injectable; default ``time.monotonic``); reply delays are real
time, since they concern the wire.
"""

from __future__ import annotations

import collections
import contextlib
import logging
import threading
import time
from collections.abc import Callable, Iterable, Mapping
from dataclasses import dataclass
from typing import Any

import can

from .. import protocol as p
from ..errors import PowerCubeError
from ..initstring import BusConfig, bus_config, open_bus
from .module import ModuleSpec, SimModule, thesis_arm_specs

log = logging.getLogger(__name__)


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


class SimulatedArm:
    """Simulated PowerCube modules on their own python-can bus, served by their own thread.

    ``bus`` is a python-can bus the simulator owns, or a configuration / init string it
    opens (``{"interface": "virtual", "channel": "arm"}``, ``"SOCKETCAN:vcan0,1000"``).
    """

    def __init__(
        self,
        bus: can.BusABC | str | Mapping[str, Any] | BusConfig,
        specs: Iterable[ModuleSpec] | None = None,
        *,
        clock: Callable[[], float] = time.monotonic,
        log_frames: int = 10_000,
    ) -> None:
        specs = list(specs) if specs is not None else thesis_arm_specs()
        ids = [s.module_id for s in specs]
        if len(set(ids)) != len(ids):
            raise PowerCubeError(f"simulated module ids {ids} contain duplicates")
        for i in ids:
            p.check_module_id(i)
        self.bus = bus if isinstance(bus, can.BusABC) else open_bus(bus_config(bus))
        self.clock = clock
        now = clock()
        self.modules: dict[int, SimModule] = {s.module_id: SimModule(s, now) for s in specs}
        self._faults: dict[int, _Faults] = {i: _Faults() for i in ids}
        self._error_frames = 0
        self._lock = threading.RLock()
        self._stop = threading.Event()
        self._thread: threading.Thread | None = None
        self._scheduled: list[tuple[float, can.Message]] = []
        self._last_due: dict[int, float] = {}
        #: Received frames (arbitration id, data), newest last, bounded.
        self.received: collections.deque[tuple[int, bytes]] = collections.deque(maxlen=log_frames)
        self.replies_sent = 0
        self.replies_dropped = 0
        self.frames_handled = 0
        self._handled = threading.Condition(self._lock)

    # -- life cycle ------------------------------------------------------------------------

    def start(self) -> SimulatedArm:
        """Start serving the bus in a background (daemon) thread."""
        if self._thread is None:
            self._thread = threading.Thread(target=self._run, name="powercube-sim",
                                            daemon=True)
            self._thread.start()
        return self

    def stop(self) -> None:
        """Stop the thread and release the bus."""
        self._stop.set()
        if self._thread is not None:
            self._thread.join(timeout=2.0)
            self._thread = None
        with contextlib.suppress(can.CanError):
            self.bus.shutdown()

    def __enter__(self) -> SimulatedArm:
        return self.start()

    def __exit__(self, *exc: object) -> None:
        self.stop()

    def _run(self) -> None:
        while not self._stop.is_set():
            with self._lock:
                wake = 0.005
                if self._scheduled:
                    wake = max(0.0, min(wake, self._scheduled[0][0] - time.monotonic()))
            try:
                msg = self.bus.recv(wake)
            except (can.CanError, OSError, ValueError):
                if self._stop.is_set():
                    return
                log.exception("simulator: receive failed")
                time.sleep(0.01)
                continue
            with self._lock:
                now = self.clock()
                if msg is not None:
                    self._handle(msg, now)
                for m in self.modules.values():
                    m.advance(now)
                self._flush()
                self._handled.notify_all()  # lets wait_for() re-check time-driven predicates

    # -- frames ----------------------------------------------------------------------------

    def _handle(self, msg: can.Message, now: float) -> None:
        if msg.is_error_frame or msg.is_remote_frame or msg.is_extended_id:
            return
        arb = msg.arbitration_id
        data = bytes(msg.data)
        if arb == p.ID_ALL:
            self.received.append((arb, data))
            for m in self.modules.values():
                m.handle_broadcast(data, now)
        else:
            base = arb & p.ID_BASE_MASK
            module = self.modules.get(arb - base) if base in (p.ID_PUT, p.ID_GET) else None
            if module is None:
                return
            self.received.append((arb, data))
            reply = module.handle(data, now)
            if reply is not None and not module.act_config & p.Config.DISABLE_ACK:
                self._reply(module.id, reply)
        self.frames_handled += 1
        self._handled.notify_all()

    def _reply(self, module: int, data: bytes) -> None:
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
        msg = can.Message(arbitration_id=p.ID_ACK + module, data=data, is_extended_id=False)
        now = time.monotonic()
        due = now
        if f.delay > 0 and (f.delay_count is None or f.delay_count > 0):
            if f.delay_count is not None:
                f.delay_count -= 1
            due = now + f.delay
        # a module answers in order: a reply never overtakes a delayed earlier one
        due = max(due, self._last_due.get(module, 0.0))
        if due <= now:
            self._send(msg)
            return
        self._last_due[module] = due
        self._scheduled.append((due, msg))
        self._scheduled.sort(key=lambda e: e[0])

    def _send(self, msg: can.Message) -> None:
        try:
            self.bus.send(msg)
            self.replies_sent += 1
            self._handled.notify_all()
        except can.CanError:
            log.exception("simulator: sending a reply failed")

    def _flush(self) -> None:
        now = time.monotonic()
        while self._scheduled and self._scheduled[0][0] <= now:
            _, msg = self._scheduled.pop(0)
            self._send(msg)

    # -- inspection ------------------------------------------------------------------------

    def snapshot(self, module: int) -> ModuleSnapshot:
        """Consistent copy of a module's state, advanced to now."""
        with self._lock:
            m = self.modules[module]
            m.advance(self.clock())
            return ModuleSnapshot(m.id, m.x, m.v, p.State(int(m.word)), m.mode, m.act_config,
                                  m.link_position())

    def wait_handled(self, count: int, timeout: float = 2.0) -> bool:
        """Wait until at least ``count`` frames have been handled (an event, not a sleep)."""
        with self._handled:
            return self._handled.wait_for(lambda: self.frames_handled >= count, timeout)

    def wait_for(self, predicate: Callable[[SimulatedArm], bool], timeout: float = 2.0) -> bool:
        """Wait (on the simulator's frame-handled condition) until ``predicate(self)`` holds;
        the predicate runs under the simulator's lock."""
        with self._handled:
            return self._handled.wait_for(lambda: predicate(self), timeout)

    def all_halted(self) -> bool:
        """Every module has HALT set."""
        with self._lock:
            return all(m.word & p.State.HALT for m in self.modules.values())

    def wait_replies_sent(self, count: int, timeout: float = 2.0) -> bool:
        """Wait until at least ``count`` replies have been sent in total."""
        with self._handled:
            return self._handled.wait_for(lambda: self.replies_sent >= count, timeout)

    def forbidden_frames(self) -> list[tuple[int, bytes]]:
        """Frames the driver must never send in normal operation (save-to-flash, DEF_*
        writes, baud change; reference §9.6) that the modules received."""
        with self._lock:
            return [(m.id, f) for m in self.modules.values() for f in m.forbidden]

    # -- fault injection -------------------------------------------------------------------

    def rewrite_replies(self, module: int, prefix: bytes, replacement: bytes | None) -> None:
        """Fault injection: every reply of ``module`` starting with ``prefix`` is replaced by
        ``replacement`` (None: stop). For replies a test defines, e.g. a firmware that answers
        a SET without the 0x64 byte."""
        with self._lock:
            self._faults[module].rewrite = None if replacement is None else (
                bytes(prefix), bytes(replacement))

    def drop_replies(self, module: int, count: int = 1) -> None:
        """Do not send the next ``count`` replies of ``module``."""
        with self._lock:
            self._faults[module].drop = count

    def delay_replies(self, module: int, delay: float, count: int | None = None) -> None:
        """Send ``module``'s replies ``delay`` s late (the next ``count``, or all)."""
        with self._lock:
            self._faults[module].delay = delay
            self._faults[module].delay_count = count

    def silence(self, module: int, silent: bool = True) -> None:
        """``module`` stops answering (it still obeys commands and broadcasts)."""
        with self._lock:
            self._faults[module].silent = silent

    def inject_error(self, module: int, bits: int = int(p.State.TOW_ERROR)) -> None:
        """``module`` enters an error state (ERROR|HALT|``bits``; power bits add
        POWERFAULT) and stops; it latches until RESET (or a power cycle)."""
        with self._lock:
            m = self.modules[module]
            m.advance(self.clock())
            m.inject_fault(bits)

    def bus_error(self, count: int = 1) -> None:
        """Send ``count`` CAN error frames (works on the virtual interface; real interfaces
        generally refuse to transmit error frames)."""
        with self._lock:
            for _ in range(count):
                self._send(can.Message(arbitration_id=0x004, data=bytes(8),
                                       is_error_frame=True, is_extended_id=False))
                self._error_frames += 1

    def power_cycle(self, module: int | None = None) -> None:
        """Switch one module (or all) off and on: clears every fault, loses HOME."""
        with self._lock:
            now = self.clock()
            for m in self.modules.values():
                if module is None or m.id == module:
                    m.power_cycle(now)

    def clear_faults(self) -> None:
        """Remove all injected reply faults (module error states stay latched)."""
        with self._lock:
            for f in self._faults.values():
                f.drop, f.delay, f.delay_count, f.silent = 0, 0.0, None, False
                f.rewrite = None
