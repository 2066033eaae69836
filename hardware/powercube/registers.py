"""``ModuleRegisters``: the parameters of the PowerCube modules of one bus (protocol
reference §3), read and written through the :class:`~.transport.Transport`.

Typed GET/SET with every reply checked, the state/position/config reads of the ``PCube_*``
calls, the probe (firmware, serial, config, state and limits, §10), the host-side limits
built from what the probe read (:mod:`.limits`), and the reading of fault states. The
commands that make the modules move are :class:`~.driver.PowerCube`'s, built on this.
"""

from __future__ import annotations

import logging
import math
from collections.abc import Iterable, Mapping, Sequence
from dataclasses import replace
from typing import Any, NoReturn

import can

from . import limits as lm
from . import protocol as p
from .errors import CommandError, ModuleFault, NeedsPowerCycle, UnexpectedReply
from .limits import Limits
from .moduleinfo import ModuleInfo
from .options import DriverOptions, DriverStats
from .transport import Transport

#: the driver's one log stream (as the transport's)
log = logging.getLogger("hardware.powercube.driver")


def checked_ids(module_ids: Sequence[int]) -> tuple[int, ...]:
    """``module_ids`` as a tuple if they are distinct valid ids 1…31 (ref §1)."""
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
    return tuple(ids)


class ModuleRegisters:
    """The parameters of the modules ``module_ids`` on ``bus`` (see the module docstring).

    ``host_limits`` maps a module id to host-side :class:`Limits`, intersected with the
    limits read from the module; ``gripper_ids`` names linear modules whose opening must stay
    in 1.0 mm … 60.0 mm (default: those whose DEF_CONFIG says LINEAR).
    """

    def __init__(self, bus: can.BusABC, module_ids: Sequence[int], *,
                 options: DriverOptions | None = None,
                 host_limits: Mapping[int, Limits] | None = None,
                 gripper_ids: Iterable[int] | None = None, owns_bus: bool = False) -> None:
        ids = checked_ids(module_ids)
        self.bus = bus
        self.module_ids: tuple[int, ...] = ids
        self.options = options or DriverOptions()
        self.stats = DriverStats()
        self.info: dict[int, ModuleInfo] = {}
        self.limits: dict[int, Limits] = {}
        self._host_limits = dict(host_limits or {})
        self._gripper_ids = set(gripper_ids) if gripper_ids is not None else None
        self._module_set = frozenset(ids)
        self.transport = Transport(bus, ids, self.options, self.stats, owns_bus=owns_bus)

    # -- requests --------------------------------------------------------------------------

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

    def _note_ack(self, module: int, frame: p.Frame, reply: bytes) -> None:
        """Log a SET/simple-motion ACK whose echo matched but which lacks the ``0x64`` byte
        (accepted unless ``strict_acks``, as libm5api does; reference §6.2 C*)."""
        if len(reply) >= 3 and reply[2] == p.ACK_OK:
            return
        self.stats.lenient_acks += 1
        log.warning("module %d acknowledged %s with %s, not ...64: accepted as libm5api does "
                    "(set DriverOptions.strict_acks to refuse it)", module,
                    p.describe_request(frame[1]), reply.hex(" "))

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

    def _get_float(self, module: int, param: int) -> float:
        value = float(self.get_param(module, param))
        if not math.isfinite(value):
            self.transport.fail(UnexpectedReply(f"module {module} returned {value} for "
                                       f"{p.describe_request(bytes((p.Cmd.GET_PARAM, param)))}",
                                       module))
        return value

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

    # -- faults ----------------------------------------------------------------------------

    def raise_if_fault(self, module: int, word: int) -> None:
        """Halt the arm and raise if the state word ``word`` holds a fault (reference §5.1):
        :class:`NeedsPowerCycle` for those RESET cannot clear, else :class:`ModuleFault`."""
        if p.needs_power_cycle(word):
            self.transport.fail(NeedsPowerCycle(
                f"module {module} reports {p.state_names(word)}: {p.fault_hint(word)}; "
                "RESET cannot clear it: switch the arm off and on", module, word))
        if p.is_fault(word):
            self.transport.fail(ModuleFault(
                f"module {module} reports {p.state_names(word)}: {p.fault_hint(word)}; "
                "call recover() to reset", module, word))

    def check_not_ok(self, module: int) -> None:
        """Short state NOT_OK is ERROR (libm5api) or "ERROR, not homed or halted"
        (manual text, reference §5.2 D): read the full word before concluding."""
        word = self.state(module)
        self.raise_if_fault(module, word)
        log.info("module %d: short state NOT_OK with state %s (not a fault)", module,
                 p.state_names(word))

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
        commands then wait for a start broadcast (``start_motion_all``)."""
        current = int(self.config(module))
        word = current | p.Config.SYNC_MOTION if enable else current & ~p.Config.SYNC_MOTION
        if word != current:
            self.set_param(module, p.Param.ACT_CONFIG, int(word))
        if module in self.info:
            self.info[module] = replace(self.info[module], act_config=int(word))
        log.info("module %d: SYNC_MOTION %s", module, "on" if enable else "off")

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
            mod_limits = self.read_limits(m)
            def_limits = Limits(*(self._get_float(m, par) for par in (
                p.Param.DEF_MINPOS, p.Param.DEF_MAXPOS, p.Param.DEF_MAXVEL,
                p.Param.DEF_MAXACC)))
            info = ModuleInfo(m, version, serial, def_config, act_config, setup, state,
                              mod_limits, def_limits)
            self.info[m] = info
            log.info("%s", info.describe())
            if act_config & p.Config.DISABLE_ACK:
                self.transport.fail(ModuleFault(
                    f"module {m} has DISABLE_ACK set in its config word: it will not answer "
                    "requests (reference §5.3); clear it with the vendor tool", m, state))
            self._update_limits(m)
        return dict(self.info)

    def read_limits(self, module: int) -> Limits:
        """``PCube_getMinPos/MaxPos/MaxVel/MaxAcc``: the module's active limits (0x45, 0x46,
        0x48, 0x4A), read fresh."""
        return Limits(*(self._get_float(module, par) for par in (
            p.Param.ACT_FMINPOS, p.Param.ACT_FMAXPOS, p.Param.ACT_FMAXVEL, p.Param.ACT_FMAXACC)))

    def _update_limits(self, module: int) -> None:
        lim = lm.host_limits(module, self.info[module].module_limits,
                             self._host_limits.get(module), gripper=self.is_gripper(module))
        self.limits[module] = lim
        log.info("module %d: host-side limits pos [%g, %g] vel %g acc %g", module,
                 lim.min_pos, lim.max_pos, lim.max_vel, lim.max_acc)

    def set_host_limits(self, module: int, limits: Limits) -> None:
        """Replace the host-side limits of ``module`` (intersected with the module's)."""
        self._host_limits[self.check_module(module)] = limits
        if module in self.info:
            self._update_limits(module)

    def is_gripper(self, module: int) -> bool:
        """True for a linear gripper module (thesis Appendix 1: positions in metres)."""
        if self._gripper_ids is not None:
            return module in self._gripper_ids
        info = self.info.get(module)
        return bool(info and info.is_linear)

    def limits_of(self, module: int) -> Limits:
        lim = self.limits.get(module)
        if lim is None:
            raise CommandError(f"module {module} has no known limits: probe() it first")
        return lim

    def check_position(self, module: int, pos: float) -> float:
        """Validate a target position against the host-side limits (refused, not clamped);
        gripper openings outside 1.0 … 60.0 mm raise :class:`GripperLimitError`."""
        return lm.check_position(module, pos, self.limits_of(module),
                                 gripper=self.is_gripper(module))
