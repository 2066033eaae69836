"""The simulated arm as a node with its own ``can.Bus`` and thread (real time).

:class:`SimulatedArm` serves a :class:`~.node.SimNode` on any python-can interface:
``virtual`` (in-process) or a real one such as SocketCAN ``vcan0`` (``modelctl sim-arm
--interface socketcan --channel vcan0``). The dynamics follow ``clock`` (injectable;
default ``time.monotonic``); reply delays are wall-clock time, since they concern the wire.
A session in simulated time uses :mod:`.lockstep` instead (no thread), a real-time session
the cross-process wire of :mod:`hardware.loopcan`.
"""

from __future__ import annotations

import contextlib
import logging
import threading
import time
from collections.abc import Callable, Iterable, Mapping
from typing import Any

import can

from ..initstring import BusConfig, bus_config, open_bus
from .controls import NodeControls
from .module import ModuleSpec
from .node import SimNode

log = logging.getLogger(__name__)


class SimulatedArm(NodeControls):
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
        latency: float = 0.0,
    ) -> None:
        self.clock = clock
        self.node = SimNode(specs, clock(), latency=latency, log_frames=log_frames)
        self.bus = bus if isinstance(bus, can.BusABC) else open_bus(bus_config(bus))
        self._lock = threading.RLock()
        self._stop = threading.Event()
        self._thread: threading.Thread | None = None
        self._handled = threading.Condition(self._lock)

    def _dynamics_now(self) -> float:
        return self.clock()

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
        node = self.node
        while not self._stop.is_set():
            with self._lock:
                wake = max(0.0, min(0.005, node.next_due - time.monotonic()))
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
                    node.receive(msg.arbitration_id, msg.data, now, time.monotonic(),
                                 is_error_frame=msg.is_error_frame,
                                 is_remote_frame=msg.is_remote_frame,
                                 is_extended_id=msg.is_extended_id)
                node.advance(now)
                self._flush()
                self._handled.notify_all()  # lets wait_for() re-check time-driven predicates

    def _flush(self) -> None:
        node = self.node
        t = time.monotonic()
        while (out := node.pop_due(t)) is not None:
            msg = can.Message(arbitration_id=out.arbitration_id, data=out.data,
                              is_extended_id=False, is_error_frame=out.is_error_frame)
            try:
                self.bus.send(msg)
            except can.CanError:
                log.exception("simulator: sending a frame failed")

    # -- inspection ------------------------------------------------------------------------

    def wait_handled(self, count: int, timeout: float = 2.0) -> bool:
        """Wait until at least ``count`` frames have been handled (an event, not a sleep)."""
        with self._handled:
            return self._handled.wait_for(lambda: self.node.frames_handled >= count, timeout)

    def wait_for(self, predicate: Callable[[SimulatedArm], bool], timeout: float = 2.0) -> bool:
        """Wait (on the simulator's frame-handled condition) until ``predicate(self)`` holds;
        the predicate runs under the simulator's lock."""
        with self._handled:
            return self._handled.wait_for(lambda: predicate(self), timeout)

    def wait_replies_sent(self, count: int, timeout: float = 2.0) -> bool:
        """Wait until at least ``count`` replies have been sent in total."""
        with self._handled:
            return self._handled.wait_for(lambda: self.node.replies_sent >= count, timeout)

    # -- fault injection beyond NodeControls -----------------------------------------------

    def bus_error(self, count: int = 1) -> None:
        """Send ``count`` CAN error frames (works on the virtual interface; real interfaces
        generally refuse to transmit error frames)."""
        with self._lock:
            self.node.error_frames_now(time.monotonic(), count)
            self._flush()
