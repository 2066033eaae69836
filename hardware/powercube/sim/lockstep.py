"""A CAN wire on simulated time: the simulated modules answer each frame as it is sent.

For a session in simulated time (``modelctl teleop`` with the simulated arm and a simulated
master, ``modelctl experiment``): no thread, no queue hand-off between threads. A
:class:`LockstepWire` carries the simulated modules (a :class:`~.node.SimNode`) and any
number of python-can bus handles (:meth:`LockstepWire.open`: the driver's, the bus
monitor's); every frame a handle sends is delivered at once to the node and to the other
handles, and the node's replies that are due are delivered to every handle before
``send`` returns. The driver and the monitor see the same bytes as on a real bus.

Time is the caller's simulation clock (an object with ``now()`` and ``sleep_until(t)``,
e.g. :class:`modelctl.clock.SimClock`). Frames carry it as their timestamp. A handle's
``recv(timeout)`` with nothing queued lets simulated time pass: up to the next reply due
(an injected delay) or by ``timeout`` (a reply that never comes), so a driver timeout
costs simulated, not wall-clock, time. The driver measures its deadlines on the same clock
(:attr:`LockstepBus.wire_time`). The same seed gives the same run, frame for frame.
"""

from __future__ import annotations

import collections
import math
from collections.abc import Callable, Iterable
from typing import Any, Protocol

import can

from hardware.loopcan.frames import ERROR, flags_of, received

from .controls import NodeControls
from .module import ModuleSpec
from .node import SimNode


class SimulationTime(Protocol):
    """What the wire needs of the simulation clock."""

    def now(self) -> float: ...

    def sleep_until(self, t: float) -> None: ...


class LockstepWire(NodeControls):
    """The simulated modules and the bus handles on one simulated wire (module docstring).

    ``specs``: the modules (default: the thesis's arm); ``clock``: the simulation clock.
    """

    def __init__(self, clock: SimulationTime, specs: Iterable[ModuleSpec] | None = None, *,
                 channel: str = "lockstep", log_frames: int = 10_000) -> None:
        self.clock = clock
        self.channel = channel
        self.node = SimNode(specs, clock.now(), log_frames=log_frames)
        self._handles: list[LockstepBus] = []
        self.frames = 0

    def _dynamics_now(self) -> float:
        return self.clock.now()

    def open(self, **kwargs: Any) -> LockstepBus:
        """A new python-can bus handle on this wire."""
        bus = LockstepBus(self, **kwargs)
        self._handles.append(bus)
        return bus

    def close(self) -> None:
        """Shut every handle down."""
        for bus in list(self._handles):
            bus.shutdown()

    def _closed(self, bus: LockstepBus) -> None:
        if bus in self._handles:
            self._handles.remove(bus)

    # -- the wire ---------------------------------------------------------------------------

    def transmit(self, sender: LockstepBus | None, msg: can.Message) -> None:
        """``msg`` on the wire now: to every other handle, then to the modules; their
        replies due now follow."""
        t = self.clock.now()
        self._deliver_due(t)
        self.frames += 1
        data = msg.data
        frame = received(t, msg.arbitration_id, data, flags_of(msg), self.channel)
        for h in self._handles:
            if h is not sender:
                h.queue.append(frame)
        self.node.receive(msg.arbitration_id, data, t, is_error_frame=msg.is_error_frame,
                          is_remote_frame=msg.is_remote_frame, is_extended_id=msg.is_extended_id)
        self._deliver_due(t)

    def _deliver_due(self, t: float) -> None:
        node = self.node
        while (out := node.pop_due(t)) is not None:
            self.frames += 1
            frame = received(t, out.arbitration_id, out.data, ERROR if out.is_error_frame else 0,
                             self.channel)
            for h in self._handles:
                h.queue.append(frame)

    def wait(self, bus: LockstepBus, timeout: float | None) -> can.Message | None:
        """The next frame for ``bus``, letting simulated time pass up to ``timeout`` s."""
        queue = bus.queue
        if queue:
            return queue.popleft()
        clock = self.clock
        t = clock.now()
        end = math.inf if timeout is None else t + max(timeout, 0.0)
        while True:
            due = self.node.next_due
            if due > end:
                if end == math.inf:
                    raise can.CanOperationError(
                        "lockstep bus: waiting without a timeout for a frame that nothing "
                        "will send (no reply is scheduled)")
                if end > t:
                    clock.sleep_until(end)
                return None
            if due > t:
                clock.sleep_until(due)
                t = clock.now()
            self._deliver_due(max(due, t))
            if queue:
                return queue.popleft()

    def wait_for(self, predicate: Callable[[LockstepWire], bool], timeout: float = 2.0
                 ) -> bool:
        """Whether ``predicate(self)`` holds (the threaded simulator's call: on the lockstep
        wire nothing runs in the background, so what holds now is final)."""
        return bool(predicate(self))

    def bus_error(self, count: int = 1) -> None:
        """Send ``count`` CAN error frames now."""
        self.node.error_frames_now(self.clock.now(), count)
        self._deliver_due(self.clock.now())


class LockstepBus(can.BusABC):
    """One python-can handle on a :class:`LockstepWire` (see the module docstring)."""

    def __init__(self, wire: LockstepWire, can_filters: Any = None, **kwargs: Any) -> None:
        self.wire = wire
        self.queue: collections.deque[can.Message] = collections.deque()
        self.channel_info = f"lockstep wire {wire.channel!r}"
        self._open = True
        super().__init__(channel=wire.channel, can_filters=can_filters, **kwargs)

    @property
    def wire_time(self) -> Any:
        """The clock the driver measures its reply deadlines on (simulated time)."""
        return self.wire.clock.now

    def send(self, msg: can.Message, timeout: float | None = None) -> None:
        if not self._open:
            raise can.CanOperationError("lockstep bus: the handle is shut down")
        self.wire.transmit(self, msg)

    def recv(self, timeout: float | None = None) -> can.Message | None:
        """The next frame that passes the filters; simulated time passes while waiting."""
        if not self._open:
            raise can.CanOperationError("lockstep bus: the handle is shut down")
        if self.queue and self._filters is None:   # the common case: a frame is there
            return self.queue.popleft()
        wire = self.wire
        clock = wire.clock
        end = None if timeout is None else clock.now() + timeout
        while True:
            left = None if end is None else max(0.0, end - clock.now())
            msg = wire.wait(self, left)
            if msg is None:
                return None
            if self._filters is None or self._matches_filters(msg):
                return msg

    def recv_all(self, timeout: float | None) -> list[can.Message]:
        """Every frame queued for this handle (after letting up to ``timeout`` s of
        simulated time pass for the first), in one call; receive filters not applied."""
        first = self.recv(timeout) if not self.queue else self.queue.popleft()
        if first is None:
            return []
        out = [first, *self.queue]
        self.queue.clear()
        return out

    def _recv_internal(self, timeout: float | None) -> tuple[can.Message | None, bool]:
        return self.recv(timeout), True

    def shutdown(self) -> None:
        if self._open:
            self._open = False
            self.wire._closed(self)
        super().shutdown()
