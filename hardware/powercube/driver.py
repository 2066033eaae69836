"""``PowerCube``: the PowerCube modules of one CAN bus, driven through python-can.

This replaces the vendor C library of thesis Appendix 1 (``m5apiw32``): each method is
named after the ``PCube_*`` call it stands for, in snake_case, with SI units (rad, rad/s,
m, s; the wire's milliseconds appear only in :mod:`.protocol`).

Request/reply discipline (protocol reference §6.1): every unicast request waits for its own
reply on ``0x0A0 + id``, matched on the id and the echoed bytes, one request in flight per
module, with a timeout and one retry. Before each request the receive queue is drained; a
frame from one of our modules found there (or arriving while it matches no outstanding
request) means a reply came late and the pairing is no longer trustworthy, which is an
error. Any failure halts every module (broadcast HALT) and latches the driver: motion is
refused until :meth:`PowerCube.recover` has reset the modules. The modules' own limits are
read and logged, never rewritten; the driver enforces its host-side limits before encoding.
"""

from __future__ import annotations

import logging
import math
import struct
import threading
import time
from collections.abc import Iterable, Mapping, Sequence
from dataclasses import dataclass, replace
from typing import Any, NoReturn

import can
import numpy as np
from can.interfaces.virtual import VirtualBus

from . import budget
from . import protocol as p
from .errors import (
    ArmHalted,
    BusError,
    CommandError,
    GripperLimitError,
    LateReply,
    LimitError,
    ModuleFault,
    NeedsPowerCycle,
    PowerCubeError,
    ReplyTimeout,
    UnexpectedReply,
    WaitTimeout,
)
from .initstring import BusConfig, bus_config, open_bus

log = logging.getLogger(__name__)


class WallClock:
    """The default clock of the driver's waits and timestamps: ``time.monotonic`` and
    ``time.sleep``. A simulation passes its own (``now()``, ``sleep(s)``) so that motion
    waits and timestamps follow simulated time; reply timeouts stay in real time, since
    they concern the wire."""

    def now(self) -> float:
        return time.monotonic()

    def sleep(self, seconds: float) -> None:
        if seconds > 0:
            time.sleep(seconds)


#: Gripper total opening range, m (thesis Appendix 1: max 60.0 mm, real minimum 1.0 mm).
GRIPPER_MIN_M = 0.001
GRIPPER_MAX_M = 0.060
#: Upper bound of frames one drain reads, so a flooded bus cannot hold the caller.
_MAX_DRAIN = 256


@dataclass(frozen=True)
class DriverOptions:
    """Behaviour the protocol reference leaves open (each marked there C*, D, I or U).

    ``timeout``: per-attempt reply timeout, s (ref §6.3: 20–50 ms with one retry, I).
    ``retries``: 1 = one resynchronised resend after a timeout, 0 = none.
    ``broadcast_dlc``: 2 = ``[cmd, 00]`` (libm5api) or 1 = ``[cmd]`` (KTH, RobWork),
    ref §2.1 D. ``strict_acks``: require the 0x64 byte of SET/simple-motion ACKs (KTH, C*;
    libm5api checks bytes 0–1 only).
    ``strict_replies``: an unexpected frame from one of our modules is an error (True) or is
    logged and dropped as libm5api does (False). ``error_frames``: "halt" or "log" on a CAN
    error frame. ``kernel_filters``: install python-can receive filters (None: all but the
    virtual interface). ``load_limit``: warn above this fraction of the bus-limited rate.
    ``retry_window``: a second retry for the same module within this many seconds means its
    replies are persistently late or lost, which is a fault (see docs/powercube-driver.md).
    """

    timeout: float = 0.03
    retries: int = 1
    broadcast_dlc: int = 2
    strict_acks: bool = True
    strict_replies: bool = True
    error_frames: str = "halt"
    kernel_filters: bool | None = None
    load_limit: float = budget.DEFAULT_LOAD_LIMIT
    poll_interval: float = 0.01
    retry_window: float = 1.0

    def __post_init__(self) -> None:
        if not (math.isfinite(self.timeout) and self.timeout > 0):
            raise CommandError(f"reply timeout {self.timeout!r} s must be a positive number")
        if self.retries not in (0, 1):
            raise CommandError("retries must be 0 or 1 (one resynchronised resend)")
        if self.broadcast_dlc not in (1, 2):
            raise CommandError("broadcast_dlc must be 1 or 2 (protocol reference §2.1)")
        if self.error_frames not in ("halt", "log"):
            raise CommandError("error_frames must be 'halt' or 'log'")


@dataclass(frozen=True)
class Limits:
    """Position (rad or m), velocity and acceleration limits of one module."""

    min_pos: float
    max_pos: float
    max_vel: float
    max_acc: float

    def intersect(self, other: Limits) -> Limits:
        """The tighter of both (positive velocity/acceleration bounds only)."""
        def tighter(a: float, b: float) -> float:
            return min(a, b) if a > 0 and b > 0 else max(a, b)
        return Limits(max(self.min_pos, other.min_pos), min(self.max_pos, other.max_pos),
                      tighter(self.max_vel, other.max_vel), tighter(self.max_acc, other.max_acc))


@dataclass(frozen=True)
class ModuleInfo:
    """What :meth:`PowerCube.probe` read from one module (protocol reference §10 step 2)."""

    module_id: int
    version: int
    serial: int
    def_config: int
    act_config: int
    setup: int | None
    state: int
    module_limits: Limits
    default_limits: Limits

    @property
    def is_linear(self) -> bool:
        """Module type from DEF_CONFIG's LINEAR bit (ref §3.2)."""
        return bool(self.def_config & p.Config.LINEAR)

    @property
    def sync_motion(self) -> bool:
        return bool(self.act_config & p.Config.SYNC_MOTION)


@dataclass
class DriverStats:
    """Counters of the driver's exchanges, for logs and the benchmark."""

    requests: int = 0
    retries: int = 0
    unexpected: int = 0
    late: int = 0
    state_frames: int = 0
    error_frames: int = 0
    clamped: int = 0
    halts: int = 0


@dataclass
class _Pending:
    module: int
    msg: can.Message
    request: bytes
    reply: bytes | None = None


class PowerCube:
    """The PowerCube modules ``module_ids`` on ``bus`` (thesis Appendix 1's ``devID``).

    ``PowerCube(bus, ids)`` probes each module (firmware version, serial, config, state and
    limits; protocol reference §10) unless ``probe=False``. ``host_limits`` maps a module id
    to host-side :class:`Limits`, intersected with the limits read from the module;
    ``gripper_ids`` names linear modules whose opening must stay in 1.0 mm … 60.0 mm
    (default: those whose DEF_CONFIG says LINEAR). ``bitrate`` (bit/s) enables the bus-budget
    warning.
    """

    def __init__(
        self,
        bus: can.BusABC,
        module_ids: Sequence[int],
        *,
        options: DriverOptions | None = None,
        host_limits: Mapping[int, Limits] | None = None,
        gripper_ids: Iterable[int] | None = None,
        bitrate: int | None = None,
        probe: bool = True,
        owns_bus: bool = False,
        clock: Any = None,
    ) -> None:
        ids = [int(m) for m in module_ids]
        if not ids:
            raise CommandError("no module ids given: pass e.g. [1, 2, 3, 4, 5, 6]")
        for m in ids:
            try:
                p.check_module_id(m)
            except ValueError as exc:
                raise CommandError(f"{exc}: fix the module id list") from None
        if len(set(ids)) != len(ids):
            raise CommandError(f"module ids {ids} contain duplicates")
        self.bus = bus
        #: ``now()``/``sleep(s)`` of motion waits and timestamps (see :class:`WallClock`)
        self.clock = clock if clock is not None else WallClock()
        self.module_ids: tuple[int, ...] = tuple(ids)
        self.options = options or DriverOptions()
        self.bitrate = bitrate
        self.stats = DriverStats()
        self.info: dict[int, ModuleInfo] = {}
        self.limits: dict[int, Limits] = {}
        self._host_limits = dict(host_limits or {})
        self._gripper_ids = set(gripper_ids) if gripper_ids is not None else None
        self._owns_bus = owns_bus
        self._lock = threading.RLock()
        self._halted: str | None = None
        self._last_retry: dict[int, float] = {}
        self._epoch = 0
        self._ack_ids = {p.ID_ACK + m: m for m in ids}
        self._state_ids = {p.ID_STATE + m: m for m in ids}
        self._closed = False
        kernel = self.options.kernel_filters
        if kernel is None:
            kernel = not isinstance(bus, VirtualBus)
        if kernel:
            bus.set_filters([
                {"can_id": p.ID_ACK, "can_mask": p.ID_BASE_MASK, "extended": False},
                {"can_id": p.ID_STATE, "can_mask": p.ID_BASE_MASK, "extended": False},
            ])
        if probe:
            self.probe()

    # -- opening and closing ---------------------------------------------------------------

    @classmethod
    def open(
        cls,
        init: str | Mapping[str, Any] | BusConfig,
        module_ids: Sequence[int],
        *,
        esd_channels: Mapping[int, str] | None = None,
        **kwargs: Any,
    ) -> PowerCube:
        """``PCube_openDevice``: open the bus from a vendor init string (``"ESD:2,1000"``,
        ``"PCAN:0,1000"``, ``"SOCKETCAN:can0,1000"``) or a python-can configuration
        (protocol reference §7), then probe the modules. The driver owns that bus."""
        config = bus_config(init, esd_channels=esd_channels)
        bus = open_bus(config)
        try:
            return cls(bus, module_ids, bitrate=kwargs.pop("bitrate", config.bitrate),
                       owns_bus=True, **kwargs)
        except BaseException:
            bus.shutdown()
            raise

    def close(self) -> None:
        """``PCube_closeDevice``: release the bus (if the driver opened it). Nothing is sent:
        streamed step commands end by themselves within their step time."""
        with self._lock:
            if self._closed:
                return
            self._closed = True
            if self._owns_bus:
                self.bus.shutdown()

    def __enter__(self) -> PowerCube:
        return self

    def __exit__(self, *exc: object) -> None:
        self.close()

    # -- state of the driver ---------------------------------------------------------------

    @property
    def halted(self) -> str | None:
        """Why the driver halted the arm, or None while motion is allowed."""
        return self._halted

    def is_gripper(self, module: int) -> bool:
        """True for a linear gripper module (thesis Appendix 1: positions in metres)."""
        if self._gripper_ids is not None:
            return module in self._gripper_ids
        info = self.info.get(module)
        return bool(info and info.is_linear)

    def rate_warning(self, rate_hz: float, n_joints: int | None = None) -> str | None:
        """Warn (log and return the text) when a cyclic command at ``rate_hz`` would use more
        than ``options.load_limit`` of the bus (worst-case bit stuffing, see budget.py)."""
        if self.bitrate is None:
            log.info("bus bit rate unknown: the bus-budget check is skipped")
            return None
        n = n_joints if n_joints is not None else len(self.module_ids)
        text = budget.rate_warning(rate_hz, n, self.bitrate, load_limit=self.options.load_limit,
                                   broadcast_dlc=self.options.broadcast_dlc)
        if text:
            log.warning("%s", text)
        return text

    # -- low-level exchange ----------------------------------------------------------------

    def _module(self, module: int) -> int:
        if module not in self._ack_ids.values():
            raise CommandError(
                f"module {module!r} is not one of this driver's modules {list(self.module_ids)}")
        return module

    def _send(self, msg: can.Message, what: str) -> None:
        try:
            self.bus.send(msg, timeout=self.options.timeout)
        except (can.CanError, OSError, ValueError) as exc:
            self._fail(BusError(f"sending {what} on 0x{msg.arbitration_id:03X} failed: {exc}; "
                                "check the adapter, cabling and termination"))

    def _halt_broadcast(self) -> None:
        frame = p.encode_broadcast(p.Cmd.HALT, self.options.broadcast_dlc)
        msg = can.Message(arbitration_id=frame[0], data=frame[1], is_extended_id=False)
        try:
            self.bus.send(msg, timeout=self.options.timeout)
            self.stats.halts += 1
        except (can.CanError, OSError, ValueError) as exc:
            log.error("HALT broadcast could not be sent (%s): the arm may still be moving", exc)

    def _fail(self, exc: PowerCubeError) -> NoReturn:
        """Halt every module (broadcast 02 on 0x100), latch, log and raise (fail safe)."""
        if not self._closed:
            self._halt_broadcast()
        if self._halted is None:
            self._halted = str(exc)
        log.error("PowerCube halted: %s", exc)
        raise exc

    def _note_retry(self, module: int, what: str) -> None:
        """A second timeout on the same module within ``options.retry_window`` is a fault:
        its replies are persistently late or lost."""
        now = time.monotonic()
        last = self._last_retry.get(module)
        if last is not None and now - last < self.options.retry_window:
            self._fail(LateReply(
                f"module {module} needed a second retry of {what} within "
                f"{self.options.retry_window:g} s: its replies are persistently late or lost; "
                "check the bus load and the module, then call recover()", module, what))
        self._last_retry[module] = now
        self.stats.retries += 1

    def _frame_problem(self, msg: can.Message, waiting_for: str) -> None:
        """Judge a frame that is not an awaited reply: ignore, log, or fail."""
        arb = msg.arbitration_id
        if msg.is_error_frame:
            self.stats.error_frames += 1
            text = (f"CAN error frame received (id 0x{arb:X}, data {bytes(msg.data).hex(' ')}) "
                    f"while {waiting_for}: check cabling, termination and bit rate")
            if self.options.error_frames == "halt":
                self._fail(BusError(text))
            log.warning("%s", text)
            return
        if msg.is_extended_id or msg.is_remote_frame:
            return
        if arb in self._state_ids:
            self.stats.state_frames += 1
            log.info("module %d sent an undocumented 0x060+id frame: %s (reference §1, U)",
                     self._state_ids[arb], bytes(msg.data).hex(" "))
            return
        module = self._ack_ids.get(arb)
        if module is None:
            return  # another node's traffic
        self.stats.unexpected += 1
        text = (f"module {module} sent an unexpected frame {bytes(msg.data).hex(' ') or '(empty)'} "
                f"while {waiting_for}")
        if self.options.strict_replies:
            cls = LateReply if waiting_for.startswith("draining") else UnexpectedReply
            self._fail(cls(f"{text}: probably a late reply to an earlier request, so replies "
                           "can no longer be paired with requests; call recover()",
                           module, waiting_for))
        log.warning("%s (dropped)", text)

    def _recv(self, timeout: float) -> can.Message | None:
        """One frame from the bus within ``timeout`` s, or None; a bus error halts the arm."""
        try:
            return self.bus.recv(timeout)
        except (can.CanError, OSError) as exc:
            self._fail(BusError(f"receiving failed: {exc}"))

    def _drain(self, quiet: bool = False) -> None:
        """Read everything already queued; a frame from our modules there is a late reply."""
        for _ in range(_MAX_DRAIN):
            msg = self._recv(0.0)
            if msg is None:
                return
            if quiet:
                log.debug("drained %s", msg)
                continue
            self._frame_problem(msg, "draining before a request")

    def _exchange(self, requests: Sequence[tuple[int, p.Frame]]) -> list[bytes]:
        """Send unicast requests (at most one per module), return their replies in order.

        Each request waits for the reply on ``0x0A0 + id`` whose first bytes echo it
        (reference §6.1); after ``options.timeout`` the unanswered ones go through
        :meth:`_resync_and_retry` (one resend), then :class:`ReplyTimeout` (arm halted).
        """
        with self._lock:
            if self._closed:
                raise PowerCubeError("the PowerCube driver is closed; open it again")
            pending: dict[int, _Pending] = {}
            order: list[_Pending] = []
            for module, (arb, data) in requests:
                if module in pending:
                    raise CommandError(f"two requests for module {module} in one exchange")
                msg = can.Message(arbitration_id=arb, data=data, is_extended_id=False)
                item = _Pending(module, msg, bytes(data))
                pending[module] = item
                order.append(item)
            self._drain()
            for item in order:
                self._send(item.msg, f"{p.describe_request(item.request)} to module {item.module}")
                self.stats.requests += 1
            deadline = time.monotonic() + self.options.timeout
            while pending:
                remaining = deadline - time.monotonic()
                if remaining <= 0:
                    self._resync_and_retry(list(pending.values()))
                    break
                msg = self._recv(remaining)
                if msg is None:
                    continue
                module = self._ack_ids.get(msg.arbitration_id)
                item = pending.get(module) if module is not None else None
                if (item is not None and not msg.is_error_frame and not msg.is_remote_frame
                        and p.matches(item.request, msg.data)):
                    item.reply = bytes(msg.data)
                    del pending[module]  # type: ignore[arg-type]
                    continue
                outstanding = ", ".join(
                    f"{p.describe_request(i.request)} from module {i.module}"
                    for i in pending.values())
                self._frame_problem(msg, f"waiting for {outstanding}")
            return [item.reply for item in order]  # type: ignore[misc]

    def _resync_and_retry(self, items: list[_Pending]) -> None:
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
            self._fail(ReplyTimeout(
                f"module {item.module} did not answer {what} within {timeout * 1e3:.0f} ms "
                "(retries disabled); the arm was halted", item.module, what))
        by_module: dict[int, tuple[_Pending, bytes, list[str]]] = {}
        for item in items:
            what = p.describe_request(item.request)
            log.warning("module %d: no reply to %s within %.0f ms; resynchronising and "
                        "retrying once", item.module, what, timeout * 1e3)
            self._note_retry(item.module, what)
            par = p.Param.DEF_VERSION if item.request[:2] == bytes(
                (p.Cmd.GET_PARAM, p.Param.ACT_STATE)) else p.Param.ACT_STATE
            arb, data = p.encode_get_param(item.module, par)
            self._send(can.Message(arbitration_id=arb, data=data, is_extended_id=False),
                       f"marker GET 0x{par:02X} to module {item.module}")
            by_module[item.module] = (item, data, ["marker"])
        deadline = time.monotonic() + timeout
        while any(stage[0] != "done" for _, _, stage in by_module.values()):
            remaining = deadline - time.monotonic()
            if remaining <= 0:
                item, _, stage = next(v for v in by_module.values() if v[2][0] != "done")
                what = p.describe_request(item.request)
                step = ("the resynchronising GET that followed it" if stage[0] == "marker"
                        else "its resent copy")
                self._fail(ReplyTimeout(
                    f"module {item.module} did not answer {what} on "
                    f"0x{item.msg.arbitration_id:03X} nor {step} within {timeout * 1e3:.0f} ms "
                    "each: check its power, id and the bit rate (a module with SCHUNK Motion "
                    "firmware uses other ids, reference §9.10); the arm was halted, call "
                    "recover() once it answers", item.module, what))
            msg = self._recv(remaining)
            if msg is None:
                continue
            module = self._ack_ids.get(msg.arbitration_id)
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
                        self._send(item.msg, f"{p.describe_request(item.request)} (retry)")
                        deadline = max(deadline, time.monotonic() + timeout)
                    continue
            waiting = ", ".join(f"module {i.module}" for i, _, st in by_module.values()
                                if st[0] != "done")
            self._frame_problem(msg, f"resynchronising with {waiting}")

    def _request(self, module: int, frame: p.Frame) -> bytes:
        return self._exchange([(self._module(module), frame)])[0]

    def _bad_reply(self, module: int, frame: p.Frame, exc: Exception) -> NoReturn:
        what = p.describe_request(frame[1])
        self._fail(UnexpectedReply(f"module {module}: wrong reply to {what}: {exc}", module, what))

    # -- parameters ------------------------------------------------------------------------

    def get_param(self, module: int, param: int) -> Any:
        """Read a parameter (``0A pp``, reference §3). Floats come back as Python floats."""
        frame = p.encode_get_param(self._module(module), param)
        reply = self._request(module, frame)
        try:
            return p.decode_get_reply(param, reply)
        except p.ReplyFormatError as exc:
            self._bad_reply(module, frame, exc)

    def get_params(self, module_params: Sequence[tuple[int, int]]) -> list[Any]:
        """Read one parameter from each of several modules in one exchange."""
        frames = [(self._module(m), p.encode_get_param(m, par)) for m, par in module_params]
        replies = self._exchange(frames)
        out = []
        for (m, par), (_, frame), reply in zip(module_params, frames, replies, strict=True):
            try:
                out.append(p.decode_get_reply(par, reply))
            except p.ReplyFormatError as exc:
                self._bad_reply(m, frame, exc)
        return out

    def set_param(self, module: int, param: int, value: float | int) -> None:
        """Write one of the parameters the driver may write (reference §3, §9.5) and check
        its ``08 pp 64`` acknowledgement."""
        try:
            frame = p.encode_set_param(self._module(module), param, value)
        except ValueError as exc:
            raise CommandError(f"module {module}: {exc}") from None
        reply = self._request(module, frame)
        try:
            p.decode_set_ack(param, reply, strict=self.options.strict_acks)
        except p.ReplyFormatError as exc:
            self._bad_reply(module, frame, exc)

    def _get_float(self, module: int, param: int) -> float:
        value = float(self.get_param(module, param))
        if not math.isfinite(value):
            self._fail(UnexpectedReply(f"module {module} returned {value} for "
                                       f"{p.describe_request(bytes((p.Cmd.GET_PARAM, param)))}",
                                       module))
        return value

    # -- probing and limits ----------------------------------------------------------------

    def probe(self) -> dict[int, ModuleInfo]:
        """Read version, serial, config words, state and limits of every module and log them
        (reference §10 step 2 and 5; the limits are read, never written)."""
        for m in self.module_ids:
            version = int(self.get_param(m, p.Param.DEF_VERSION))
            serial, def_config, act_config, state = (
                int(self.get_param(m, par)) for par in (
                    p.Param.DEF_SERIALNO, p.Param.DEF_CONFIG, p.Param.ACT_CONFIG,
                    p.Param.ACT_STATE))
            setup = int(self.get_param(m, p.Param.DEF_SETUP)) if p.supports_setup_word(
                version) else None
            mod_limits = Limits(*(self._get_float(m, par) for par in (
                p.Param.ACT_FMINPOS, p.Param.ACT_FMAXPOS, p.Param.ACT_FMAXVEL,
                p.Param.ACT_FMAXACC)))
            def_limits = Limits(*(self._get_float(m, par) for par in (
                p.Param.DEF_MINPOS, p.Param.DEF_MAXPOS, p.Param.DEF_MAXVEL,
                p.Param.DEF_MAXACC)))
            info = ModuleInfo(m, version, serial, def_config, act_config, setup, state,
                              mod_limits, def_limits)
            self.info[m] = info
            log.info("module %d: firmware 0x%04X serial %d %s config 0x%08X (SYNC_MOTION %s, "
                     "WATCHDOG %s) state %s limits pos [%g, %g] vel %g acc %g (defaults pos "
                     "[%g, %g] vel %g acc %g)", m, version, serial,
                     "linear" if info.is_linear else "rotary", act_config,
                     info.sync_motion, bool(act_config & p.Config.WATCHDOG_ENABLE),
                     p.state_names(state), mod_limits.min_pos, mod_limits.max_pos,
                     mod_limits.max_vel, mod_limits.max_acc, def_limits.min_pos,
                     def_limits.max_pos, def_limits.max_vel, def_limits.max_acc)
            if act_config & p.Config.DISABLE_ACK:
                self._fail(ModuleFault(
                    f"module {m} has DISABLE_ACK set in its config word: it will not answer "
                    "requests (reference §5.3); clear it with the vendor tool", m, state))
            self._update_limits(m)
        return dict(self.info)

    def _update_limits(self, module: int) -> None:
        info = self.info[module]
        lim = info.module_limits
        if module in self._host_limits:
            lim = lim.intersect(self._host_limits[module])
        if self.is_gripper(module):
            lim = lim.intersect(Limits(GRIPPER_MIN_M, GRIPPER_MAX_M, 0.0, 0.0))
        if lim.min_pos > lim.max_pos:
            raise CommandError(
                f"module {module}: host limits [{lim.min_pos}, {lim.max_pos}] are empty after "
                "intersecting with the module's own limits; fix the configured limits")
        self.limits[module] = lim
        log.info("module %d: host-side limits pos [%g, %g] vel %g acc %g", module,
                 lim.min_pos, lim.max_pos, lim.max_vel, lim.max_acc)

    def set_host_limits(self, module: int, limits: Limits) -> None:
        """Replace the host-side limits of ``module`` (intersected with the module's)."""
        self._host_limits[self._module(module)] = limits
        if module in self.info:
            self._update_limits(module)

    def read_limits(self, module: int) -> Limits:
        """``PCube_getMinPos/MaxPos/MaxVel/MaxAcc``: the module's active limits (0x45, 0x46,
        0x48, 0x4A), read fresh."""
        return Limits(*(self._get_float(module, par) for par in (
            p.Param.ACT_FMINPOS, p.Param.ACT_FMAXPOS, p.Param.ACT_FMAXVEL, p.Param.ACT_FMAXACC)))

    # -- reads -----------------------------------------------------------------------------

    def state(self, module: int) -> p.State:
        """``PCube_getModuleState``: the 32-bit state word (0x27, reference §5.1)."""
        return p.State(int(self.get_param(module, p.Param.ACT_STATE)))

    def states(self, modules: Sequence[int] | None = None) -> list[p.State]:
        """State words of several modules, one exchange."""
        ms = list(modules) if modules is not None else list(self.module_ids)
        return [p.State(int(v)) for v in self.get_params([(m, p.Param.ACT_STATE) for m in ms])]

    def position(self, module: int) -> float:
        """``PCube_getPos``: actual position, rad or m (0x3C)."""
        return self._get_float(module, p.Param.ACT_FPOS)

    def velocity(self, module: int) -> float:
        """``PCube_getVel``: actual velocity, rad/s or m/s (0x41)."""
        return self._get_float(module, p.Param.ACT_FVEL)

    def pos_state_dio(self, module: int) -> tuple[float, p.ShortState, int]:
        """``PCube_getPosStateDio`` (0x62): position, short state and DIO in one reply;
        firmware-gated as in libm5api (reference §3.2)."""
        info = self.info.get(module)
        if info is not None and not p.supports_pos_state_dio(info.version):
            raise CommandError(f"module {module} firmware 0x{info.version:04X} has no 0x62 read")
        return self.get_param(module, p.Param.ACT_FPOSSTATEDIO)  # type: ignore[no-any-return]

    def config(self, module: int) -> p.Config:
        """``PCube_getConfig``: the active config word (0x39, reference §5.3)."""
        return p.Config(int(self.get_param(module, p.Param.ACT_CONFIG)))

    # -- configuration ---------------------------------------------------------------------

    def set_config(self, module: int, word: int) -> None:
        """``PCube_setConfig``: write the active config word (0x39). Changing a bit whose
        meaning is unknown (M3_COMPATIBLE, SYNC_TRANSMIT, reference §4.3) or DISABLE_ACK is
        refused: read the word and change only the bits you mean (see set_sync_motion)."""
        current = int(self.config(module))
        changed = (current ^ int(word)) & (p.UNKNOWN_CONFIG_BITS | p.Config.DISABLE_ACK)
        if changed:
            raise CommandError(
                f"module {module}: refusing to change config bits {p.Config(changed)!r} "
                "(meaning unknown or disabling replies, reference §4.3/§5.3)")
        self.set_param(module, p.Param.ACT_CONFIG, int(word))

    def set_sync_motion(self, module: int, enable: bool = True) -> None:
        """Set/clear SYNC_MOTION by read-modify-write of 0x39 (reference §4.3): motion
        commands then wait for :meth:`start_motion_all`."""
        current = int(self.config(module))
        word = current | p.Config.SYNC_MOTION if enable else current & ~p.Config.SYNC_MOTION
        if word != current:
            self.set_param(module, p.Param.ACT_CONFIG, int(word))
        if module in self.info:
            self.info[module] = replace(self.info[module], act_config=int(word))
        log.info("module %d: SYNC_MOTION %s", module, "on" if enable else "off")

    # -- commands --------------------------------------------------------------------------

    def _command(self, module: int, cmd: p.Cmd) -> None:
        frame = p.encode_command(self._module(module), cmd)
        reply = self._request(module, frame)
        try:
            p.decode_command_ack(cmd, reply)
        except p.ReplyFormatError as exc:
            self._bad_reply(module, frame, exc)

    def reset(self, module: int) -> None:
        """``PCube_resetModule``: clear a module's error/halt state (``00``). Faults that
        need a power cycle stay set (reference §9.4). Does not clear the driver's latch;
        :meth:`recover` does."""
        self._command(module, p.Cmd.RESET)

    def reset_all(self, *, broadcast: bool = False) -> None:
        """``PCube_resetAll``: reset every module, unicast with acknowledgement (default) or
        as libm5api does with the unanswered ``00 00`` broadcast (reference §4.2)."""
        with self._lock:
            if broadcast:
                self._broadcast(p.Cmd.RESET)
            else:
                for m in self.module_ids:
                    self.reset(m)

    def home(self, module: int) -> None:
        """``PCube_homeModule``: start the homing run (``01``). It moves the axis."""
        self._check_motion_allowed()
        self._command(module, p.Cmd.HOME)

    def halt(self, module: int) -> None:
        """``PCube_haltModule``: emergency stop of one module (``02``); it then refuses
        motion until RESET (reference §9.3)."""
        self._command(module, p.Cmd.HALT)

    def halt_all(self, reason: str = "halt requested") -> None:
        """``PCube_haltAll``: HALT broadcast (``02`` on 0x100, no reply) and latch the driver
        with ``reason`` until :meth:`recover`."""
        with self._lock:
            self._halt_broadcast()
            if self._halted is None:
                self._halted = reason
            log.warning("PowerCube halted: %s", reason)

    def _broadcast(self, cmd: p.Cmd) -> None:
        arb, data = p.encode_broadcast(cmd, self.options.broadcast_dlc)
        with self._lock:
            self._send(can.Message(arbitration_id=arb, data=data, is_extended_id=False),
                       f"broadcast {cmd.name}")

    def start_motion_all(self) -> None:
        """``PCube_startMotionAll``: ``0F`` broadcast, starts motions queued while
        SYNC_MOTION is set (reference §4.3)."""
        self._check_motion_allowed()
        self._broadcast(p.Cmd.START_MOVE)

    def serve_watchdog_all(self) -> None:
        """``PCube_serveWatchdogAll``: ``07`` broadcast (reference §6.4). The watchdog's
        timeout and reaction are unknown (U); the driver never enables it."""
        self._broadcast(p.Cmd.WATCHDOG)

    def recover(self, *, settle: float = 0.0) -> None:
        """Recovery after a halt or error: drain, RESET every module (acknowledged), read the
        states; clears the driver latch when every module is free of faults. Raises
        :class:`NeedsPowerCycle` for faults RESET cannot clear (reference §9.3, §9.4)."""
        with self._lock:
            self._drain(quiet=True)
            for m in self.module_ids:
                self._command(m, p.Cmd.RESET)
            if settle > 0:
                self.clock.sleep(settle)
            for m, word in zip(self.module_ids, self.states(), strict=True):
                if p.needs_power_cycle(word):
                    raise NeedsPowerCycle(
                        f"module {m} state {p.state_names(word)} after RESET: "
                        f"{p.fault_hint(word)}; switch the arm off and on", m, word)
                if p.is_fault(word):
                    raise ModuleFault(f"module {m} still reports {p.state_names(word)} after "
                                      f"RESET: {p.fault_hint(word)}", m, word)
            log.info("PowerCube recovered (was: %s)", self._halted)
            self._halted = None
            self._epoch += 1

    # -- limits and validation -------------------------------------------------------------

    def _check_motion_allowed(self) -> None:
        if self._halted is not None:
            raise ArmHalted(f"the arm is halted ({self._halted}); call recover() to reset "
                            "the modules before moving")

    def _limits_of(self, module: int) -> Limits:
        lim = self.limits.get(module)
        if lim is None:
            raise CommandError(f"module {module} has no known limits: probe() it first")
        return lim

    def check_position(self, module: int, pos: float) -> float:
        """Validate a target position against the host-side limits (refused, not clamped);
        gripper openings outside 1.0 … 60.0 mm raise :class:`GripperLimitError`."""
        value = float(pos)
        if not math.isfinite(value):
            raise CommandError(f"module {module}: target position {pos!r} is not finite")
        lim = self._limits_of(module)
        if self.is_gripper(module):
            if value < GRIPPER_MIN_M or value > GRIPPER_MAX_M or not (
                    lim.min_pos <= value <= lim.max_pos):
                raise GripperLimitError(
                    f"gripper (module {module}) opening {value * 1e3:.2f} mm refused before "
                    f"sending: allowed {max(lim.min_pos, GRIPPER_MIN_M) * 1e3:.1f} … "
                    f"{min(lim.max_pos, GRIPPER_MAX_M) * 1e3:.1f} mm (below 1.0 mm the "
                    "gripper errors and may need a power cycle, thesis Appendix 1)")
        elif not lim.min_pos <= value <= lim.max_pos:
            raise LimitError(f"module {module}: target {value:.4f} outside the limits "
                             f"[{lim.min_pos:.4f}, {lim.max_pos:.4f}]; nothing was sent")
        return value

    def _clamp(self, module: int, value: float, bound: float, what: str) -> float:
        v = float(value)
        if not math.isfinite(v):
            raise CommandError(f"module {module}: {what} {value!r} is not finite")
        if bound > 0 and abs(v) > bound:
            log.warning("module %d: %s %g clamped to the limit %g", module, what, v, bound)
            self.stats.clamped += 1
            v = math.copysign(bound, v)
        return v

    def _ramp_args(self, module: int, vel: float, acc: float) -> tuple[float, float]:
        lim = self._limits_of(module)
        v = self._clamp(module, vel, lim.max_vel, "ramp velocity")
        a = self._clamp(module, acc, lim.max_acc, "ramp acceleration")
        if v <= 0 or a <= 0:
            raise CommandError(f"module {module}: ramp velocity and acceleration must be > 0")
        return v, a

    # -- motion ----------------------------------------------------------------------------

    def _move(self, module: int, frame: p.Frame) -> p.MotionAck | None:
        self._check_motion_allowed()
        motion = frame[1][1]
        reply = self._request(module, frame)
        try:
            ack = p.decode_motion_ack(motion, reply, strict=self.options.strict_acks)
        except p.ReplyFormatError as exc:
            self._bad_reply(module, frame, exc)
        if ack is not None and ack.short_state & p.ShortState.NOT_OK:
            self._check_not_ok(module)
        return ack

    def _check_not_ok(self, module: int) -> None:
        """Short state NOT_OK is ERROR (libm5api) or "ERROR, not homed or halted"
        (manual text, reference §5.2 D): read the full word before concluding."""
        word = self.state(module)
        self._raise_if_fault(module, word)
        log.info("module %d: short state NOT_OK with state %s (not a fault)", module,
                 p.state_names(word))

    def _raise_if_fault(self, module: int, word: int) -> None:
        if p.needs_power_cycle(word):
            self._fail(NeedsPowerCycle(
                f"module {module} reports {p.state_names(word)}: {p.fault_hint(word)}; "
                "RESET cannot clear it: switch the arm off and on", module, word))
        if p.is_fault(word):
            self._fail(ModuleFault(
                f"module {module} reports {p.state_names(word)}: {p.fault_hint(word)}; "
                "call recover() to reset", module, word))

    def set_ramp_vel(self, module: int, vel: float) -> None:
        """``PCube_setRampVel``: ramp velocity for ramp moves (0x4F), clamped to max vel."""
        v = self._clamp(module, vel, self._limits_of(self._module(module)).max_vel, "ramp velocity")
        if v <= 0:
            raise CommandError(f"module {module}: ramp velocity must be > 0")
        self.set_param(module, p.Param.ACT_FRAMPVEL, v)

    def set_ramp_acc(self, module: int, acc: float) -> None:
        """``PCube_setRampAcc``: ramp acceleration (0x50), clamped to max acc."""
        a = self._clamp(module, acc, self._limits_of(self._module(module)).max_acc,
                        "ramp acceleration")
        if a <= 0:
            raise CommandError(f"module {module}: ramp acceleration must be > 0")
        self.set_param(module, p.Param.ACT_FRAMPACC, a)

    def move_pos(self, module: int, pos: float) -> None:
        """``PCube_movePos``: ramp move (``0B 04``) with the last ramp vel/acc."""
        frame = p.encode_move_ramp(self._module(module), self.check_position(module, pos))
        self._move(module, frame)

    def move_pos_extended(self, module: int, pos: float) -> p.MotionAck:
        """``PCube_movePosExtended`` (``0B 0E``): returns position, short state, DIO."""
        frame = p.encode_move_ramp(self._module(module), self.check_position(module, pos), True)
        return self._move(module, frame)  # type: ignore[return-value]

    def move_ramp(self, module: int, pos: float, vel: float, acc: float) -> None:
        """``PCube_moveRamp(pos, vel, acc)``: ``08 4F``, ``08 50``, ``0B 04`` with every ACK
        checked (libm5api ignored the first two, reference §4.2). The gripper's position
        command per thesis Appendix 1."""
        self._ramp(module, pos, vel, acc, extended=False)

    def move_ramp_extended(self, module: int, pos: float, vel: float, acc: float
                           ) -> p.MotionAck:
        """``PCube_moveRampExtended``: as :meth:`move_ramp`, last frame ``0B 0E``."""
        return self._ramp(module, pos, vel, acc, extended=True)  # type: ignore[return-value]

    def _ramp(self, module: int, pos: float, vel: float, acc: float, extended: bool
              ) -> p.MotionAck | None:
        target = self.check_position(module, pos)
        v, a = self._ramp_args(module, vel, acc)
        self._check_motion_allowed()
        with self._lock:
            self.set_param(module, p.Param.ACT_FRAMPVEL, v)
            self.set_param(module, p.Param.ACT_FRAMPACC, a)
            return self._move(module, p.encode_move_ramp(module, target, extended))

    def _step_frame(self, module: int, pos: float, t: float, extended: bool) -> p.Frame:
        target = self.check_position(module, pos)
        try:
            p.step_time_ms(t)
        except ValueError as exc:
            raise CommandError(f"module {module}: {exc}") from None
        lim = self._limits_of(module)
        info = self.info.get(module)
        if lim.max_vel > 0 and info is not None:
            here = self.position(module)
            if abs(target - here) > lim.max_vel * t * 1.0001:
                raise LimitError(f"module {module}: step of {target - here:+.4f} in {t} s "
                                 f"exceeds the velocity limit {lim.max_vel}")
        return p.encode_move_step(module, target, t, extended)

    def move_step(self, module: int, pos: float, t: float) -> None:
        """``PCube_moveStep``: reach ``pos`` in ``t`` seconds (``0B 06 <pos> <ms>``)."""
        self._move(module, self._step_frame(self._module(module), pos, t, False))

    def move_step_extended(self, module: int, pos: float, t: float) -> p.MotionAck:
        """``PCube_moveStepExtended`` (``0B 10``): returns position, short state, DIO."""
        return self._move(module, self._step_frame(self._module(module), pos, t, True))  # type: ignore

    def move_vel(self, module: int, vel: float) -> None:
        """``PCube_moveVel`` (``0B 07``): keeps moving until a new command, HALT or an error
        ("less safe", reference §9.7). Clamped to the velocity limit."""
        v = self._clamp(module, vel, self._limits_of(self._module(module)).max_vel, "velocity")
        self._move(module, p.encode_move_vel(module, v))

    def move_vel_extended(self, module: int, vel: float) -> p.MotionAck:
        """``PCube_moveVelExtended`` (``0B 11``)."""
        v = self._clamp(module, vel, self._limits_of(self._module(module)).max_vel, "velocity")
        return self._move(module, p.encode_move_vel(module, v, True))  # type: ignore

    # -- waits -----------------------------------------------------------------------------

    def wait_motion_end(self, modules: Sequence[int] | None = None, timeout: float = 30.0
                        ) -> list[p.State]:
        """``PCube_waitForMotionEnd`` / thesis Appendix 1's loop: poll the state words until
        no module has MOTION; abort on a fault or after ``timeout`` s (arm halted)."""
        ms = list(modules) if modules is not None else list(self.module_ids)
        clock = self.clock
        deadline = clock.now() + timeout
        while True:
            words = self.states(ms)
            for m, w in zip(ms, words, strict=True):
                self._raise_if_fault(m, w)
            if all(p.motion_finished(w) for w in words):
                return words
            if clock.now() > deadline:
                busy = [m for m, w in zip(ms, words, strict=True) if not p.motion_finished(w)]
                self._fail(WaitTimeout(f"modules {busy} still moving after {timeout} s"))
            clock.sleep(self.options.poll_interval)

    def wait_home_end(self, module: int, timeout: float = 15.0) -> p.State:
        """``PCube_waitForHomeEnd``: poll until HOME and RAMP_END (reference §5.1); abort on
        a fault or after ``timeout`` (the IPA driver gives up after 15 s, §9.1)."""
        clock = self.clock
        deadline = clock.now() + timeout
        while True:
            word = self.state(module)
            self._raise_if_fault(module, word)
            if p.homing_finished(word):
                return word
            if clock.now() > deadline:
                self._fail(WaitTimeout(f"module {module} did not finish homing in {timeout} s"))
            clock.sleep(self.options.poll_interval)

    def home_if_needed(self, module: int, timeout: float = 15.0) -> bool:
        """Home ``module`` if its HOME bit is clear, wait for the end (reference §9.1).
        Returns True if it homed."""
        word = self.state(module)
        if word & p.State.HOME:
            log.info("module %d already homed", module)
            return False
        log.info("module %d: HOME clear, homing", module)
        self.home(module)
        self.wait_home_end(module, timeout)
        return True

    # -- the control loop's cyclic command -------------------------------------------------

    def cyclic(self, joints: Sequence[int], *, horizon: float = 0.01, max_dt: float = 0.05
               ) -> CyclicStep:
        """Build the control loop's cyclic command for ``joints`` (reference §6.5)."""
        return CyclicStep(self, joints, horizon=horizon, max_dt=max_dt)


class CyclicStep:
    """One extended step command per joint per cycle plus the start broadcast (reference
    §6.5, the IPA/KTH scheme).

    ``send(q, dt)`` sends ``0B 10 <q_i> <ms>`` to every joint with step time
    ``min(dt, max_dt) + horizon`` (so a lost host stops the arm after at most one step
    time, §9.7), waits for the extended ACKs (position before the step, short state, DIO),
    then broadcasts ``0F``. Targets outside the host limits, NaN, a wrong count or a bad
    ``dt`` are refused and halt the arm; a command further than ``max_vel · dt`` from the
    previous one is clamped to that distance (counted in ``stats.clamped``). Frames, buffers
    and lookup tables are built once;
    :attr:`position`, :attr:`short_state` and :attr:`dio` are updated in place.
    """

    def __init__(self, driver: PowerCube, joints: Sequence[int], *, horizon: float,
                 max_dt: float) -> None:
        if not joints:
            raise CommandError("the cyclic command needs at least one joint")
        for j in joints:
            driver._module(j)
        if not (math.isfinite(horizon) and 0 <= horizon <= 1.0):
            raise CommandError(f"horizon {horizon!r} s must be in 0 … 1 s")
        if not (math.isfinite(max_dt) and 0 < max_dt <= 1.0):
            raise CommandError(f"max_dt {max_dt!r} s must be in (0, 1] s")
        self.driver = driver
        self.joints: tuple[int, ...] = tuple(joints)
        self.horizon = horizon
        self.max_dt = max_dt
        n = len(self.joints)
        self.n = n
        self._msgs = [can.Message(arbitration_id=p.ID_PUT + j,
                                  data=bytearray((p.Cmd.SET_MOVE, p.Motion.FSTEP_EXT, 0, 0, 0, 0,
                                                  0, 0)), is_extended_id=False)
                      for j in self.joints]
        arb, data = p.encode_start_motion_all(driver.options.broadcast_dlc)
        self._start = can.Message(arbitration_id=arb, data=data, is_extended_id=False)
        self._index = [-1] * 32
        for i, j in enumerate(self.joints):
            self._index[j] = i
        self._got = [False] * n
        lims = [driver._limits_of(j) for j in self.joints]
        self._lo = np.array([lim.min_pos for lim in lims])
        self._hi = np.array([lim.max_pos for lim in lims])
        self._vmax = np.array([lim.max_vel if lim.max_vel > 0 else np.inf for lim in lims])
        self._dmax = np.zeros(n)
        self._delta = np.zeros(n)
        self._cmd = np.zeros(n)
        self.position = np.zeros(n)
        self.short_state = np.zeros(n, dtype=np.uint8)
        self.dio = np.zeros(n, dtype=np.uint8)
        self.timestamp = 0.0
        self.cycles = 0
        self._epoch = -1
        self._unpack = struct.Struct("<fBB").unpack_from
        self._pack = struct.Struct("<fH").pack_into

    def prime(self) -> None:
        """Read the joints' positions; they start the commanded trajectory."""
        values = self.driver.get_params([(j, p.Param.ACT_FPOS) for j in self.joints])
        for i, v in enumerate(values):
            self.position[i] = v
            self._cmd[i] = v
        self._epoch = self.driver._epoch

    def _refuse(self, exc: PowerCubeError) -> NoReturn:
        self.driver._fail(exc)

    def send(self, q: np.ndarray, dt: float) -> None:
        """One control cycle (see the class docstring). Raises after halting the arm on any
        refused input, missing/wrong ACK or module fault."""
        drv = self.driver
        drv._check_motion_allowed()
        if self._epoch != drv._epoch:
            self.prime()
        if not isinstance(q, np.ndarray) or q.shape != (self.n,):
            shape = getattr(q, "shape", None) or len(q)
            self._refuse(CommandError(
                f"cyclic command needs {self.n} joint values (one per joint {list(self.joints)}), "
                f"got shape {shape}"))
        if not (math.isfinite(dt) and dt > 0):
            self._refuse(CommandError(f"cycle time dt={dt!r} s must be a positive number"))
        if not np.isfinite(q).all():
            self._refuse(CommandError(f"cyclic command contains NaN/inf: {q.tolist()}"))
        if (q < self._lo).any() or (q > self._hi).any():
            bad = [j for j, v, lo, hi in zip(self.joints, q, self._lo, self._hi, strict=True)
                   if not lo <= v <= hi]
            self._refuse(LimitError(f"cyclic command outside the host limits on joints {bad}: "
                                    f"{q.tolist()}"))
        t = min(dt, self.max_dt) + self.horizon
        t_ms = round(t * 1000.0)
        if t_ms < 1:
            t_ms = 1
        # velocity limit on the commanded trajectory: |q - previous command| <= vmax * dt
        np.multiply(self._vmax, min(dt, self.max_dt), out=self._dmax)
        np.subtract(q, self._cmd, out=self._delta)
        if (np.abs(self._delta) > self._dmax).any():
            drv.stats.clamped += 1
            np.clip(self._delta, -self._dmax, self._dmax, out=self._delta)
        np.add(self._cmd, self._delta, out=self._cmd)
        with drv._lock:
            drv._drain()
            pack = self._pack
            for i, msg in enumerate(self._msgs):
                pack(msg.data, 2, self._cmd[i], t_ms)
                drv._send(msg, f"step command to module {self.joints[i]}")
            drv.stats.requests += self.n
            self._collect(t_ms)
            for i in range(self.n):
                if self.short_state[i] & p.ShortState.NOT_OK:
                    drv._check_not_ok(self.joints[i])
            drv._send(self._start, "start-motion broadcast")
        self.cycles += 1

    def _accept(self, i: int, d: bytes | bytearray) -> None:
        drv = self.driver
        if len(d) < 8:
            drv._fail(UnexpectedReply(
                f"module {self.joints[i]}: extended step ACK {bytes(d).hex(' ')} has "
                f"{len(d)} bytes, not 8", self.joints[i], "MOVE FSTEP_EXT"))
        pos, short, dio = self._unpack(d, 2)
        if not math.isfinite(pos):
            drv._fail(UnexpectedReply(f"module {self.joints[i]} acknowledged with position "
                                      f"{pos}", self.joints[i], "MOVE FSTEP_EXT"))
        self.position[i] = pos
        self.short_state[i] = short
        self.dio[i] = dio
        self._got[i] = True

    def _collect(self, t_ms: int) -> None:
        drv = self.driver
        got = self._got
        for i in range(self.n):
            got[i] = False
        pending = self.n
        deadline = time.monotonic() + drv.options.timeout
        recv = drv.bus.recv
        index = self._index
        while pending:
            remaining = deadline - time.monotonic()
            if remaining <= 0:
                missing = [_Pending(self.joints[i], self._msgs[i], bytes(self._msgs[i].data))
                           for i in range(self.n) if not got[i]]
                drv._resync_and_retry(missing)
                for item in missing:
                    self._accept(self._index[item.module], item.reply)  # type: ignore[arg-type]
                break
            try:
                msg = recv(remaining)
            except (can.CanError, OSError) as exc:
                drv._fail(BusError(f"receiving failed: {exc}"))
            if msg is None:
                continue
            arb = msg.arbitration_id - p.ID_ACK
            if 0 < arb < 32 and not msg.is_error_frame and not msg.is_extended_id:
                i = index[arb]
                d = msg.data
                if i >= 0 and not got[i] and len(d) >= 2 and d[0] == p.Cmd.SET_MOVE \
                        and d[1] == p.Motion.FSTEP_EXT:
                    self._accept(i, d)
                    pending -= 1
                    continue
            drv._frame_problem(msg, "waiting for the step ACKs")
        self.timestamp = drv.clock.now()
