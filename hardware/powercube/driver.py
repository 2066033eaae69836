"""``PowerCube``: the PowerCube modules of one CAN bus, driven through python-can.

This replaces the vendor C library of thesis Appendix 1 (``m5apiw32``): each method is
named after the ``PCube_*`` call it stands for, in snake_case, with SI units (rad, rad/s,
m, s; the wire's milliseconds appear only in :mod:`.protocol`). Requests and replies go
through :class:`~.transport.Transport` (matching, resynchronisation, the one retry, the halt
latch); the loop's cyclic command is :class:`~.cyclic.CyclicStep`.

Any failure halts every module (broadcast HALT) and latches the driver: motion is refused
until :meth:`PowerCube.recover` has reset the modules. The modules' own limits are read and
logged, never rewritten; the driver enforces its host-side limits before encoding. A move
queued under SYNC_MOTION is tracked until a start broadcast starts it, so that no unrelated
broadcast starts it and no wait reports it done before it ran.
"""

from __future__ import annotations

import logging
import math
from collections.abc import Iterable, Mapping, Sequence
from dataclasses import dataclass, replace
from typing import Any, NoReturn

import can

from . import budget
from . import protocol as p
from .cyclic import CyclicStep
from .errors import (
    ArmHalted,
    CommandError,
    GripperLimitError,
    LimitError,
    ModuleFault,
    NeedsPowerCycle,
    UnexpectedReply,
    WaitTimeout,
)
from .initstring import BusConfig, bus_config, open_bus
from .options import DriverOptions, DriverStats, WallClock
from .transport import Transport

__all__ = ["GRIPPER_MAX_M", "GRIPPER_MIN_M", "CyclicStep", "DriverOptions", "DriverStats",
           "Limits", "ModuleInfo", "PowerCube", "WallClock"]

log = logging.getLogger(__name__)

#: Gripper total opening range, m (thesis Appendix 1: max 60.0 mm, real minimum 1.0 mm).
GRIPPER_MIN_M = 0.001
GRIPPER_MAX_M = 0.060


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
        self._module_set = frozenset(ids)
        self.transport = Transport(bus, ids, self.options, self.stats, owns_bus=owns_bus)
        #: modules holding a motion command queued under SYNC_MOTION that no start broadcast
        #: has started yet (see :meth:`start_motion_all`, :meth:`wait_motion_end`)
        self._queued: set[int] = set()
        #: motion commands sent to each module outside the cyclic command (moves, homing): a
        #: cyclic command re-reads its joints' positions when their count changed, since its
        #: previous target is then stale
        self.motion_counts: dict[int, int] = dict.fromkeys(ids, 0)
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
        self.transport.close()

    def __enter__(self) -> PowerCube:
        return self

    def __exit__(self, *exc: object) -> None:
        self.close()

    # -- state of the driver ---------------------------------------------------------------

    @property
    def halted(self) -> str | None:
        """Why the driver halted the arm, or None while motion is allowed."""
        return self.transport.halted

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

    def check_module(self, module: int) -> int:
        if module not in self._module_set:
            raise CommandError(
                f"module {module!r} is not one of this driver's modules {list(self.module_ids)}")
        return module

    def _request(self, module: int, frame: p.Frame) -> bytes:
        return self.transport.exchange([(self.check_module(module), frame)])[0]

    def _bad_reply(self, module: int, frame: p.Frame, exc: Exception) -> NoReturn:
        what = p.describe_request(frame[1])
        self.transport.fail(UnexpectedReply(f"module {module}: wrong reply to {what}: {exc}",
                                            module, what))

    # -- parameters ------------------------------------------------------------------------

    def get_param(self, module: int, param: int) -> Any:
        """Read a parameter (``0A pp``, reference §3). Floats come back as Python floats."""
        frame = p.encode_get_param(self.check_module(module), param)
        reply = self._request(module, frame)
        try:
            return p.decode_get_reply(param, reply)
        except p.ReplyFormatError as exc:
            self._bad_reply(module, frame, exc)

    def get_params(self, module_params: Sequence[tuple[int, int]]) -> list[Any]:
        """Read one parameter from each of several modules in one exchange."""
        frames = [(self.check_module(m), p.encode_get_param(m, par)) for m, par in module_params]
        replies = self.transport.exchange(frames)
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
            frame = p.encode_set_param(self.check_module(module), param, value)
        except ValueError as exc:
            raise CommandError(f"module {module}: {exc}") from None
        reply = self._request(module, frame)
        try:
            p.decode_set_ack(param, reply, strict=self.options.strict_acks)
        except p.ReplyFormatError as exc:
            self._bad_reply(module, frame, exc)
        self._note_ack(module, frame, reply)

    def _note_ack(self, module: int, frame: p.Frame, reply: bytes) -> None:
        """Log a SET/simple-motion ACK whose echo matched but which lacks the ``0x64`` byte
        (accepted unless ``strict_acks``, as libm5api does; reference §6.2 C*)."""
        if len(reply) >= 3 and reply[2] == p.ACK_OK:
            return
        self.stats.lenient_acks += 1
        log.warning("module %d acknowledged %s with %s, not ...64: accepted as libm5api does "
                    "(set DriverOptions.strict_acks to refuse it)", module,
                    p.describe_request(frame[1]), reply.hex(" "))

    def _get_float(self, module: int, param: int) -> float:
        value = float(self.get_param(module, param))
        if not math.isfinite(value):
            self.transport.fail(UnexpectedReply(f"module {module} returned {value} for "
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
                self.transport.fail(ModuleFault(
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
        self._host_limits[self.check_module(module)] = limits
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
        if module in self.info:
            self.info[module] = replace(self.info[module], act_config=int(word))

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
        frame = p.encode_command(self.check_module(module), cmd)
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
        with self.transport.lock:
            if broadcast:
                self._broadcast(p.Cmd.RESET)
            else:
                for m in self.module_ids:
                    self.reset(m)

    def home(self, module: int) -> None:
        """``PCube_homeModule``: start the homing run (``01``). It moves the axis."""
        self.check_motion_allowed()
        self.motion_counts[self.check_module(module)] += 1
        self._command(module, p.Cmd.HOME)

    def halt(self, module: int) -> None:
        """``PCube_haltModule``: emergency stop of one module (``02``); it then refuses
        motion until RESET (reference §9.3)."""
        self._command(module, p.Cmd.HALT)

    def halt_all(self, reason: str = "halt requested") -> None:
        """``PCube_haltAll``: HALT broadcast (``02`` on 0x100, no reply) and latch the driver
        with ``reason`` until :meth:`recover`."""
        with self.transport.lock:
            self.transport.latch(reason)
            log.warning("PowerCube halted: %s", reason)

    def _broadcast(self, cmd: p.Cmd) -> None:
        arb, data = p.encode_broadcast(cmd, self.options.broadcast_dlc)
        with self.transport.lock:
            self.transport.send(can.Message(arbitration_id=arb, data=data, is_extended_id=False),
                       f"broadcast {cmd.name}")

    def start_motion_all(self) -> None:
        """``PCube_startMotionAll``: ``0F`` broadcast, starts every motion queued while
        SYNC_MOTION is set (reference §4.3): the caller's explicit request, as in thesis
        Appendix 1."""
        self.check_motion_allowed()
        with self.transport.lock:
            self._broadcast(p.Cmd.START_MOVE)
            self._queued.clear()

    @property
    def has_queued_moves(self) -> bool:
        """Some module holds a move queued under SYNC_MOTION (cheap: the loop asks it every
        cycle)."""
        return bool(self._queued)

    @property
    def queued_moves(self) -> frozenset[int]:
        """Modules holding a move queued under SYNC_MOTION that no start broadcast has
        started yet."""
        return frozenset(self._queued)

    def check_start_broadcast(self, modules: Iterable[int], what: str) -> None:
        """Before a start broadcast meant for ``modules`` only: a move queued on any other
        module would be started by it, so that is refused (arm halted, reason given)."""
        stale = sorted(self._queued.difference(modules))
        if stale:
            self.transport.fail(CommandError(
                f"modules {stale} hold a queued move (SYNC_MOTION) that the start broadcast of "
                f"{what} would start: start it with start_motion_all() or cancel it; the arm "
                "was halted"))

    def start_motion(self, modules: Iterable[int], what: str = "a single-module move") -> None:
        """``0F`` broadcast to start the moves queued on ``modules``; refused (arm halted)
        if another module holds a queued move it would start too."""
        self.check_motion_allowed()
        with self.transport.lock:
            self.check_start_broadcast(modules, what)
            self._broadcast(p.Cmd.START_MOVE)
            self._queued.clear()

    def serve_watchdog_all(self) -> None:
        """``PCube_serveWatchdogAll``: ``07`` broadcast (reference §6.4). The watchdog's
        timeout and reaction are unknown (U); the driver never enables it."""
        self._broadcast(p.Cmd.WATCHDOG)

    def recover(self) -> None:
        """Recovery after a halt or error, with the hardware-proven timing of the IPA driver's
        ``Recover`` (reference §9.3): HALT broadcast, wait ``options.halt_wait`` ("after halt
        the modules don't accept move commands any more, they first have to be reseted"),
        RESET every module (acknowledged), wait ``options.reset_wait`` ("time for reboot"),
        then read the states. Clears the driver latch when every module is free of faults;
        raises :class:`NeedsPowerCycle` for faults RESET cannot clear (reference §9.4). The
        waits follow the driver's clock."""
        opts = self.options
        with self.transport.lock:
            self.transport.halt_broadcast()
            self.clock.sleep(opts.halt_wait)
            self.transport.drain(quiet=True)
            for m in self.module_ids:
                self._command(m, p.Cmd.RESET)
            self.clock.sleep(opts.reset_wait)
            self.transport.drain(quiet=True)
            # RESET stops the modules; a command queued under SYNC_MOTION is presumed gone
            # with it (simulator assumption, docs/powercube-driver.md)
            self._queued.clear()
            for m, word in zip(self.module_ids, self.states(), strict=True):
                if p.needs_power_cycle(word):
                    raise NeedsPowerCycle(
                        f"module {m} state {p.state_names(word)} after RESET: "
                        f"{p.fault_hint(word)}; switch the arm off and on", m, word)
                if p.is_fault(word):
                    raise ModuleFault(f"module {m} still reports {p.state_names(word)} after "
                                      f"RESET: {p.fault_hint(word)}", m, word)
            log.info("PowerCube recovered (was: %s)", self.transport.unlatch())

    # -- limits and validation -------------------------------------------------------------

    def check_motion_allowed(self) -> None:
        halted = self.transport.halted
        if halted is not None:
            raise ArmHalted(f"the arm is halted ({halted}); call recover() to reset "
                            "the modules before moving")

    def limits_of(self, module: int) -> Limits:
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
        lim = self.limits_of(module)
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
        lim = self.limits_of(module)
        v = self._clamp(module, vel, lim.max_vel, "ramp velocity")
        a = self._clamp(module, acc, lim.max_acc, "ramp acceleration")
        if v <= 0 or a <= 0:
            raise CommandError(f"module {module}: ramp velocity and acceleration must be > 0")
        return v, a

    # -- motion ----------------------------------------------------------------------------

    def _move(self, module: int, frame: p.Frame) -> p.MotionAck | None:
        self.check_motion_allowed()
        motion = frame[1][1]
        self.motion_counts[module] += 1
        reply = self._request(module, frame)
        try:
            ack = p.decode_motion_ack(motion, reply, strict=self.options.strict_acks)
        except p.ReplyFormatError as exc:
            self._bad_reply(module, frame, exc)
        if not p.is_extended(motion):
            self._note_ack(module, frame, reply)
        info = self.info.get(module)
        if info is None or info.sync_motion:
            self._queued.add(module)  # waits for a start broadcast (reference §4.3)
        if ack is not None and ack.short_state & p.ShortState.NOT_OK:
            self.check_not_ok(module)
        return ack

    def check_not_ok(self, module: int) -> None:
        """Short state NOT_OK is ERROR (libm5api) or "ERROR, not homed or halted"
        (manual text, reference §5.2 D): read the full word before concluding."""
        word = self.state(module)
        self.raise_if_fault(module, word)
        log.info("module %d: short state NOT_OK with state %s (not a fault)", module,
                 p.state_names(word))

    def raise_if_fault(self, module: int, word: int) -> None:
        if p.needs_power_cycle(word):
            self.transport.fail(NeedsPowerCycle(
                f"module {module} reports {p.state_names(word)}: {p.fault_hint(word)}; "
                "RESET cannot clear it: switch the arm off and on", module, word))
        if p.is_fault(word):
            self.transport.fail(ModuleFault(
                f"module {module} reports {p.state_names(word)}: {p.fault_hint(word)}; "
                "call recover() to reset", module, word))

    def set_ramp_vel(self, module: int, vel: float) -> None:
        """``PCube_setRampVel``: ramp velocity for ramp moves (0x4F), clamped to max vel."""
        lim = self.limits_of(self.check_module(module))
        v = self._clamp(module, vel, lim.max_vel, "ramp velocity")
        if v <= 0:
            raise CommandError(f"module {module}: ramp velocity must be > 0")
        self.set_param(module, p.Param.ACT_FRAMPVEL, v)

    def set_ramp_acc(self, module: int, acc: float) -> None:
        """``PCube_setRampAcc``: ramp acceleration (0x50), clamped to max acc."""
        a = self._clamp(module, acc, self.limits_of(self.check_module(module)).max_acc,
                        "ramp acceleration")
        if a <= 0:
            raise CommandError(f"module {module}: ramp acceleration must be > 0")
        self.set_param(module, p.Param.ACT_FRAMPACC, a)

    def move_pos(self, module: int, pos: float) -> None:
        """``PCube_movePos``: ramp move (``0B 04``) with the last ramp vel/acc."""
        frame = p.encode_move_ramp(self.check_module(module), self.check_position(module, pos))
        self._move(module, frame)

    def move_pos_extended(self, module: int, pos: float) -> p.MotionAck:
        """``PCube_movePosExtended`` (``0B 0E``): returns position, short state, DIO."""
        frame = p.encode_move_ramp(self.check_module(module), self.check_position(module, pos),
                                   True)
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
        self.check_motion_allowed()
        with self.transport.lock:
            self.set_param(module, p.Param.ACT_FRAMPVEL, v)
            self.set_param(module, p.Param.ACT_FRAMPACC, a)
            return self._move(module, p.encode_move_ramp(module, target, extended))

    def _step_frame(self, module: int, pos: float, t: float, extended: bool) -> p.Frame:
        target = self.check_position(module, pos)
        try:
            p.step_time_ms(t)
        except ValueError as exc:
            raise CommandError(f"module {module}: {exc}") from None
        lim = self.limits_of(module)
        info = self.info.get(module)
        if lim.max_vel > 0 and info is not None:
            here = self.position(module)
            if abs(target - here) > lim.max_vel * t * 1.0001:
                raise LimitError(f"module {module}: step of {target - here:+.4f} in {t} s "
                                 f"exceeds the velocity limit {lim.max_vel}")
        return p.encode_move_step(module, target, t, extended)

    def move_step(self, module: int, pos: float, t: float) -> None:
        """``PCube_moveStep``: reach ``pos`` in ``t`` seconds (``0B 06 <pos> <ms>``)."""
        self._move(module, self._step_frame(self.check_module(module), pos, t, False))

    def move_step_extended(self, module: int, pos: float, t: float) -> p.MotionAck:
        """``PCube_moveStepExtended`` (``0B 10``): returns position, short state, DIO."""
        return self._move(module, self._step_frame(self.check_module(module), pos, t, True))  # type: ignore

    def move_vel(self, module: int, vel: float) -> None:
        """``PCube_moveVel`` (``0B 07``): keeps moving until a new command, HALT or an error
        ("less safe", reference §9.7). Clamped to the velocity limit."""
        v = self._clamp(module, vel, self.limits_of(self.check_module(module)).max_vel, "velocity")
        self._move(module, p.encode_move_vel(module, v))

    def move_vel_extended(self, module: int, vel: float) -> p.MotionAck:
        """``PCube_moveVelExtended`` (``0B 11``)."""
        v = self._clamp(module, vel, self.limits_of(self.check_module(module)).max_vel, "velocity")
        return self._move(module, p.encode_move_vel(module, v, True))  # type: ignore

    # -- waits -----------------------------------------------------------------------------

    def wait_motion_end(self, modules: Sequence[int] | None = None, timeout: float = 30.0
                        ) -> list[p.State]:
        """``PCube_waitForMotionEnd`` / thesis Appendix 1's loop: poll the state words until
        no module has MOTION; abort on a fault or after ``timeout`` s (arm halted)."""
        ms = list(modules) if modules is not None else list(self.module_ids)
        queued = sorted(self._queued.intersection(ms))
        if queued:
            self.transport.fail(CommandError(
                f"modules {queued} hold a move queued under SYNC_MOTION that has not started, "
                "so waiting for its end would report a move that never ran: call "
                "start_motion_all() first; the arm was halted"))
        clock = self.clock
        deadline = clock.now() + timeout
        while True:
            words = self.states(ms)
            for m, w in zip(ms, words, strict=True):
                self.raise_if_fault(m, w)
            if all(p.motion_finished(w) for w in words):
                return words
            if clock.now() > deadline:
                busy = [m for m, w in zip(ms, words, strict=True) if not p.motion_finished(w)]
                self.transport.fail(WaitTimeout(f"modules {busy} still moving after {timeout} s"))
            clock.sleep(self.options.poll_interval)

    def wait_home_end(self, module: int, timeout: float = 15.0) -> p.State:
        """``PCube_waitForHomeEnd``: poll until HOME and RAMP_END (reference §5.1); abort on
        a fault or after ``timeout`` (the IPA driver gives up after 15 s, §9.1)."""
        clock = self.clock
        deadline = clock.now() + timeout
        while True:
            word = self.state(module)
            self.raise_if_fault(module, word)
            if p.homing_finished(word):
                return word
            if clock.now() > deadline:
                self.transport.fail(WaitTimeout(
                    f"module {module} did not finish homing in {timeout} s"))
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

