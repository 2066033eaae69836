"""The request/reply transport of one PowerCube bus: exchange, resynchronisation, retries.

Request/reply discipline (protocol reference §6.1): every unicast request waits for its own
reply on ``0x0A0 + id``, matched on the id and the echoed bytes, one request in flight per
module, with a timeout and one retry. Before each request the receive queue is drained; a
frame from one of our modules found there (or arriving while it matches no outstanding
request) means a reply came late and the pairing is no longer trustworthy, which is an
error. Any failure halts every module (broadcast HALT) and latches the transport: the
driver refuses motion until its ``recover()`` has reset the modules.

Every deadline, timeout and retry window here (and in the cyclic command) is measured on
the wire's clock, :attr:`Transport.now`: ``bus.wire_time`` when the bus has one (a lockstep
simulated bus, whose ``recv(timeout)`` advances its own clock), else ``time.monotonic``.
Motion waits are not the wire's: they follow the driver's ``clock``.

The public API used by the driver, the cyclic command and the gripper: :meth:`exchange`,
:meth:`send`, :meth:`recv`, :meth:`drain`, :meth:`frame_problem`, :meth:`resync_and_retry`,
:meth:`fail`, :meth:`latch`, :meth:`unlatch`, :attr:`halted`, :attr:`epoch`, :attr:`lock`,
:attr:`now`.
"""

from __future__ import annotations

import logging
import threading
import time
from collections.abc import Callable, Sequence
from dataclasses import dataclass
from typing import NoReturn

import can
from can.interfaces.virtual import VirtualBus

from . import protocol as p
from .errors import (
    BusError,
    CommandError,
    HaltedByBus,
    LateReply,
    PowerCubeError,
    ReplyTimeout,
    UnexpectedReply,
)
from .options import DriverOptions, DriverStats

log = logging.getLogger("hardware.powercube.driver")

#: Upper bound of frames one drain reads, so a flooded bus cannot hold the caller.
MAX_DRAIN = 256


@dataclass
class Pending:
    """One unicast request waiting for its reply."""

    module: int
    msg: can.Message
    request: bytes
    reply: bytes | None = None


def wire_clock(bus: object) -> Callable[[], float]:
    """The clock the bus's ``recv`` timeouts run on: its ``wire_time`` if it has a callable
    one, else ``time.monotonic``."""
    clock = getattr(bus, "wire_time", None)
    return clock if callable(clock) else time.monotonic


class Transport:
    """Requests and replies of the modules ``module_ids`` on ``bus`` (see the module
    docstring). ``on_halt`` callables run after every HALT broadcast (e.g. to stop serving a
    watchdog). ``now`` is the clock of every deadline (default :func:`wire_clock` of
    ``bus``), kept as :attr:`now`."""

    def __init__(self, bus: can.BusABC, module_ids: Sequence[int], options: DriverOptions,
                 stats: DriverStats, *, owns_bus: bool = False,
                 now: Callable[[], float] | None = None) -> None:
        self.bus = bus
        #: seconds on the wire's clock: every reply deadline and retry window is measured on it
        self.now: Callable[[], float] = now if now is not None else wire_clock(bus)
        self.options = options
        self.stats = stats
        self.lock = threading.RLock()
        self.closed = False
        self.on_halt: list[Callable[[], None]] = []
        self._owns_bus = owns_bus
        self._halted: str | None = None
        self._epoch = 0
        self._last_retry: dict[int, float] = {}
        self.ack_ids = {p.ID_ACK + m: m for m in module_ids}
        self._state_ids = {p.ID_STATE + m: m for m in module_ids}
        kernel = options.kernel_filters
        if kernel is None:
            kernel = not isinstance(bus, VirtualBus)
        if kernel:
            bus.set_filters([
                {"can_id": p.ID_ACK, "can_mask": p.ID_BASE_MASK, "extended": False},
                {"can_id": p.ID_STATE, "can_mask": p.ID_BASE_MASK, "extended": False},
                # broadcasts of other nodes: a HALT from the bus monitor stops the arm
                {"can_id": p.ID_ALL, "can_mask": 0x7FF, "extended": False},
            ])

    def close(self) -> None:
        """Release the bus if the transport owns it; idempotent."""
        with self.lock:
            if self.closed:
                return
            self.closed = True
            if self._owns_bus:
                self.bus.shutdown()

    # -- the halt latch --------------------------------------------------------------------

    @property
    def halted(self) -> str | None:
        """Why the arm was halted, or None while motion is allowed."""
        return self._halted

    @property
    def epoch(self) -> int:
        """Counts :meth:`unlatch` calls: a cyclic command primed before a recovery re-reads
        the positions."""
        return self._epoch

    def latch(self, reason: str) -> None:
        """Broadcast HALT (unless closed) and latch ``reason`` (the first one is kept)."""
        if not self.closed:
            self.halt_broadcast()
        if self._halted is None:
            self._halted = reason
        for callback in list(self.on_halt):
            callback()

    def unlatch(self) -> str | None:
        """Clear the latch after a successful recovery; returns the old reason."""
        reason, self._halted = self._halted, None
        self._epoch += 1
        return reason

    def send(self, msg: can.Message, what: str) -> None:
        try:
            self.bus.send(msg, timeout=self.options.timeout)
        except (can.CanError, OSError, ValueError) as exc:
            self.fail(BusError(f"sending {what} on 0x{msg.arbitration_id:03X} failed: {exc}; "
                                "check the adapter, cabling and termination"))

    def halt_broadcast(self) -> None:
        frame = p.encode_broadcast(p.Cmd.HALT, self.options.broadcast_dlc)
        msg = can.Message(arbitration_id=frame[0], data=frame[1], is_extended_id=False)
        try:
            self.bus.send(msg, timeout=self.options.timeout)
            self.stats.halts += 1
        except (can.CanError, OSError, ValueError) as exc:
            log.error("HALT broadcast could not be sent (%s): the arm may still be moving", exc)

    def fail(self, exc: PowerCubeError) -> NoReturn:
        """Halt every module (broadcast 02 on 0x100), latch, log and raise (fail safe)."""
        self.latch(str(exc))
        log.error("PowerCube halted: %s", exc)
        raise exc

    def _note_retry(self, module: int, what: str) -> None:
        """A second timeout on the same module within ``options.retry_window`` is a fault:
        its replies are persistently late or lost."""
        t = self.now()
        last = self._last_retry.get(module)
        if last is not None and t - last < self.options.retry_window:
            self.fail(LateReply(
                f"module {module} needed a second retry of {what} within "
                f"{self.options.retry_window:g} s: its replies are persistently late or lost; "
                "check the bus load and the module, then call recover()", module, what))
        self._last_retry[module] = t
        self.stats.retries += 1

    def frame_problem(self, msg: can.Message, waiting_for: str) -> None:
        """Judge a frame that is not an awaited reply: ignore, log, or fail."""
        arb = msg.arbitration_id
        if msg.is_error_frame:
            self.stats.error_frames += 1
            text = (f"CAN error frame received (id 0x{arb:X}, data {bytes(msg.data).hex(' ')}) "
                    f"while {waiting_for}: check cabling, termination and bit rate")
            if self.options.error_frames == "halt":
                self.fail(BusError(text))
            log.warning("%s", text)
            return
        if msg.is_extended_id or msg.is_remote_frame:
            return
        if arb == p.ID_ALL:
            data = msg.data
            if len(data) >= 1 and data[0] == p.Cmd.HALT:
                # this driver never receives its own frames: another node halted the arm
                self.fail(HaltedByBus(
                    f"another node on the bus broadcast HALT while {waiting_for} (the bus "
                    "monitor, or an emergency stop): every module stopped; find out why, then "
                    "call recover()"))
            return
        if arb in self._state_ids:
            self.stats.state_frames += 1
            log.info("module %d sent an undocumented 0x060+id frame: %s (reference §1, U)",
                     self._state_ids[arb], bytes(msg.data).hex(" "))
            return
        module = self.ack_ids.get(arb)
        if module is None:
            return  # another node's traffic
        self.stats.unexpected += 1
        text = (f"module {module} sent an unexpected frame {bytes(msg.data).hex(' ') or '(empty)'} "
                f"while {waiting_for}")
        if self.options.strict_replies:
            cls = LateReply if waiting_for.startswith("draining") else UnexpectedReply
            self.fail(cls(f"{text}: probably a late reply to an earlier request, so replies "
                           "can no longer be paired with requests; call recover()",
                           module, waiting_for))
        log.warning("%s (dropped)", text)

    def recv(self, timeout: float) -> can.Message | None:
        """One frame from the bus within ``timeout`` s, or None; a bus error halts the arm."""
        try:
            return self.bus.recv(timeout)
        except (can.CanError, OSError) as exc:
            self.fail(BusError(f"receiving failed: {exc}"))

    def drain(self, quiet: bool = False) -> None:
        """Read everything already queued; a frame from our modules there is a late reply."""
        for _ in range(MAX_DRAIN):
            msg = self.recv(0.0)
            if msg is None:
                return
            if quiet:
                log.debug("drained %s", msg)
                continue
            self.frame_problem(msg, "draining before a request")

    def exchange(self, requests: Sequence[tuple[int, p.Frame]]) -> list[bytes]:
        """Send unicast requests (at most one per module), return their replies in order.

        Each request waits for the reply on ``0x0A0 + id`` whose first bytes echo it
        (reference §6.1); after ``options.timeout`` the unanswered ones go through
        :meth:`resync_and_retry` (one resend), then :class:`ReplyTimeout` (arm halted).
        """
        with self.lock:
            if self.closed:
                raise PowerCubeError("the PowerCube driver is closed; open it again")
            pending: dict[int, Pending] = {}
            order: list[Pending] = []
            for module, (arb, data) in requests:
                if module in pending:
                    raise CommandError(f"two requests for module {module} in one exchange")
                msg = can.Message(arbitration_id=arb, data=data, is_extended_id=False)
                item = Pending(module, msg, bytes(data))
                pending[module] = item
                order.append(item)
            self.drain()
            for item in order:
                self.send(item.msg, f"{p.describe_request(item.request)} to module {item.module}")
                self.stats.requests += 1
            now = self.now
            deadline = now() + self.options.timeout
            while pending:
                remaining = deadline - now()
                if remaining <= 0:
                    self.resync_and_retry(list(pending.values()))
                    break
                msg = self.recv(remaining)
                if msg is None:
                    continue
                module = self.ack_ids.get(msg.arbitration_id)
                item = pending.get(module) if module is not None else None
                if (item is not None and not msg.is_error_frame and not msg.is_remote_frame
                        and p.matches(item.request, msg.data)):
                    item.reply = bytes(msg.data)
                    del pending[module]  # type: ignore[arg-type]
                    continue
                outstanding = ", ".join(
                    f"{p.describe_request(i.request)} from module {i.module}"
                    for i in pending.values())
                self.frame_problem(msg, f"waiting for {outstanding}")
            return [item.reply for item in order]  # type: ignore[misc]

    def resync_and_retry(self, items: list[Pending]) -> None:
        """Timeout path of every exchange: the one retry, made safe without sequence numbers.

        A plain resend would leave it open whether a later reply answers the first or the
        second request (reference §6.1). So each module that did not answer first gets a
        marker request (GET ACT_STATE, or GET DEF_VERSION when the request itself reads the
        state). A module answers in order, so a reply to the original request that arrives
        before the marker's reply is that request's late answer (accepted, counted as late);
        once the marker's reply is in, nothing older can follow, and a request still without
        answer is resent once. A missing marker or retry reply raises
        :class:`ReplyTimeout`; a second timeout on the same module within
        ``options.retry_window`` raises :class:`LateReply`. Either halts the arm.
        """
        timeout = self.options.timeout
        if self.options.retries == 0:
            item = items[0]
            what = p.describe_request(item.request)
            self.fail(ReplyTimeout(
                f"module {item.module} did not answer {what} within {timeout * 1e3:.0f} ms "
                "(retries disabled); the arm was halted", item.module, what))
        by_module: dict[int, tuple[Pending, bytes, list[str]]] = {}
        for item in items:
            what = p.describe_request(item.request)
            log.warning("module %d: no reply to %s within %.0f ms; resynchronising and "
                        "retrying once", item.module, what, timeout * 1e3)
            self._note_retry(item.module, what)
            par = p.Param.DEF_VERSION if item.request[:2] == bytes(
                (p.Cmd.GET_PARAM, p.Param.ACT_STATE)) else p.Param.ACT_STATE
            arb, data = p.encode_get_param(item.module, par)
            self.send(can.Message(arbitration_id=arb, data=data, is_extended_id=False),
                       f"marker GET 0x{par:02X} to module {item.module}")
            by_module[item.module] = (item, data, ["marker"])
        now = self.now
        deadline = now() + timeout
        while any(stage[0] != "done" for _, _, stage in by_module.values()):
            remaining = deadline - now()
            if remaining <= 0:
                item, _, stage = next(v for v in by_module.values() if v[2][0] != "done")
                what = p.describe_request(item.request)
                step = ("the resynchronising GET that followed it" if stage[0] == "marker"
                        else "its resent copy")
                self.fail(ReplyTimeout(
                    f"module {item.module} did not answer {what} on "
                    f"0x{item.msg.arbitration_id:03X} nor {step} within {timeout * 1e3:.0f} ms "
                    "each: check its power, id and the bit rate (a module with SCHUNK Motion "
                    "firmware uses other ids, reference §9.10); the arm was halted, call "
                    "recover() once it answers", item.module, what))
            msg = self.recv(remaining)
            if msg is None:
                continue
            module = self.ack_ids.get(msg.arbitration_id)
            entry = by_module.get(module) if module is not None else None
            if entry is not None and not msg.is_error_frame and not msg.is_remote_frame:
                item, marker, stage = entry
                if stage[0] != "done" and item.reply is None and p.matches(item.request,
                                                                           msg.data):
                    item.reply = bytes(msg.data)
                    if stage[0] == "marker":
                        self.stats.late += 1
                        log.warning("module %d: late reply to %s accepted (it came before "
                                    "the marker's)", item.module,
                                    p.describe_request(item.request))
                    else:
                        stage[0] = "done"
                    continue
                if stage[0] == "marker" and p.matches(marker, msg.data):
                    if item.reply is not None:
                        stage[0] = "done"
                    else:
                        stage[0] = "retry"
                        self.send(item.msg, f"{p.describe_request(item.request)} (retry)")
                        deadline = max(deadline, now() + timeout)
                    continue
            waiting = ", ".join(f"module {i.module}" for i, _, st in by_module.values()
                                if st[0] != "done")
            self.frame_problem(msg, f"resynchronising with {waiting}")
