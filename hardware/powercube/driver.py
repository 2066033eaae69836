"""``PowerCube``: the PowerCube modules of one CAN bus, driven through python-can.

This replaces the vendor C library of thesis Appendix 1 (``m5apiw32``): each method is
named after the ``PCube_*`` call it stands for, in snake_case, with SI units (rad, rad/s,
m, s; the wire's milliseconds appear only in :mod:`.protocol`). Requests and replies go
through :class:`~.transport.Transport` (matching, resynchronisation, the one retry, the halt
latch); parameters, reads, the probe and the host-side limits are
:class:`~.registers.ModuleRegisters`'; this module adds the commands that make the modules
move. The loop's cyclic command, :class:`~.cyclic.CyclicStep`, is built on a driver.

Any failure halts every module (broadcast HALT) and latches the driver: motion is refused
until :meth:`PowerCube.recover` has reset the modules. The modules' own limits are read and
logged, never rewritten; the driver enforces its host-side limits before encoding. A move
queued under SYNC_MOTION is tracked until a start broadcast starts it, so that no unrelated
broadcast starts it and no wait reports it done before it ran.
"""

from __future__ import annotations

import logging
from collections.abc import Iterable, Mapping, Sequence
from typing import Any

import can

from . import budget
from . import limits as lm
from . import protocol as p
from .errors import ArmHalted, CommandError, ModuleFault, NeedsPowerCycle, WaitTimeout
from .initstring import BusConfig, bus_config, open_bus
from .limits import GRIPPER_MAX_M, GRIPPER_MIN_M, Limits
from .moduleinfo import ModuleInfo
from .options import DriverOptions, DriverStats, WallClock
from .registers import ModuleRegisters

__all__ = ["GRIPPER_MAX_M", "GRIPPER_MIN_M", "DriverOptions", "DriverStats", "Limits",
           "ModuleInfo", "PowerCube", "WallClock"]

log = logging.getLogger(__name__)


class PowerCube(ModuleRegisters):
    """The PowerCube modules ``module_ids`` on ``bus`` (thesis Appendix 1's ``devID``).

    ``PowerCube(bus, ids)`` probes each module (firmware version, serial, config, state and
    limits; protocol reference §10) unless ``probe=False``. ``host_limits`` maps a module id
    to host-side :class:`Limits`, intersected with the limits read from the module;
    ``gripper_ids`` names linear modules whose opening must stay in 1.0 mm … 60.0 mm
    (default: those whose DEF_CONFIG says LINEAR). ``bitrate`` (bit/s) enables the bus-budget
    warning. ``clock`` (``now()``/``sleep(s)``, default :class:`WallClock`) paces motion
    waits, recovery waits and timestamps; reply deadlines are the transport's, on the wire's
    clock (:attr:`.transport.Transport.now`).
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
        super().__init__(bus, module_ids, options=options, host_limits=host_limits,
                         gripper_ids=gripper_ids, owns_bus=owns_bus)
        #: ``now()``/``sleep(s)`` of motion waits and timestamps (see :class:`WallClock`)
        self.clock = clock if clock is not None else WallClock()
        self.bitrate = bitrate
        #: modules holding a motion command queued under SYNC_MOTION that no start broadcast
        #: has started yet (see :meth:`start_motion_all`, :meth:`wait_motion_end`)
        self._queued: set[int] = set()
        #: motion commands sent to each module outside the cyclic command (moves, homing): a
        #: cyclic command re-reads its joints' positions when their count changed, since its
        #: previous target is then stale
        self.motion_counts: dict[int, int] = dict.fromkeys(self.module_ids, 0)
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

    def check_motion_allowed(self) -> None:
        halted = self.transport.halted
        if halted is not None:
            raise ArmHalted(f"the arm is halted ({halted}); call recover() to reset "
                            "the modules before moving")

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

    # -- clamped motion arguments ----------------------------------------------------------

    def _clamp(self, module: int, value: float, bound: float, what: str) -> float:
        v, clamped = lm.clamp(module, value, bound, what)
        if clamped:
            log.warning("module %d: %s %g clamped to the limit %g", module, what, float(value),
                        bound)
            self.stats.clamped += 1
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
        max_vel = self.limits_of(module).max_vel
        if max_vel > 0 and module in self.info:
            lm.check_step(module, target, self.position(module), t, max_vel)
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
