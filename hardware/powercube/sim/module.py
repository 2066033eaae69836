"""One simulated PowerCube module: the protocol's replies and plausible dynamics.

Pure state machine, no bus and no thread: :meth:`SimModule.handle` takes a request's data
bytes and the current time and returns the reply bytes (or None), :meth:`SimModule.advance`
integrates the motion up to a time. The bus node in :mod:`.node` wires it to python-can.

What the protocol reference states is followed exactly (frames, replies, state bits). Where
it is silent the simulator makes a documented choice (see ``docs/powercube-driver.md``):
a module in ERROR/HALT acknowledges motion commands but ignores them; a motion command to a
module that needs homing and is not homed sets ERROR; a step command arriving while a step
runs is buffered (FULLBUFFER), a newer one replacing the buffered one; a linear module told
to go below its real minimum (the thesis's 1.0 mm) ends in a power fault once it gets
there; RESET stops motion.

Inventions without a public source (each marked ``ASSUMPTION`` where it is made, and listed
in ``docs/powercube-driver.md``; no driver test relies on one alone): a refused SET is
answered ``08 pp 00``; unicast ``07`` (watchdog) and ``10`` (save parameters) are answered
with a one-byte echo; a GET of a parameter the simulator does not know gets no reply; HALT
sets HALT without ERROR; RESET and HALT drop a command queued under SYNC_MOTION.

``ModuleSpec.direction`` / ``zero_offset`` model a module mounted the other way round or
with its zero elsewhere than the model's (issue 13): the simulated module's own
coordinates are all it reports, and the arm's link angle is
``model_angle = zero_offset + direction · module_position`` (:meth:`SimModule.link_position`).
"""

from __future__ import annotations

import math
import struct
from dataclasses import dataclass, field
from types import SimpleNamespace
from typing import ClassVar

from .. import protocol as p

#: the state bits as plain ints (``p.State``'s IntFlag arithmetic costs microseconds per
#: operation, and the modules run it for every frame)
S = SimpleNamespace(**{m.name: int(m) for m in p.State})
_POWER_CYCLE_BITS = int(p.POWER_CYCLE_BITS)
_WATCHDOG_ENABLE = int(p.Config.WATCHDOG_ENABLE)
_SYNC_MOTION = int(p.Config.SYNC_MOTION)
_MOTION_BITS = (S.MOTION | S.RAMP_ACC | S.RAMP_STEADY | S.RAMP_DEC | S.RAMP_END
                | S.INPROGRESS | S.FULLBUFFER)
#: Faults RESET clears (reference §5.1): everything but the power-cycle bits.
_RESETTABLE = (S.ERROR | S.HALT | S.POWERFAULT | S.TOW_ERROR | S.COMM_ERROR | S.CURLIMIT
               | S.BEYOND_SOFT | S.POW_VOLT_ERR)
_SUBSTEP = 0.001  # integration step of ramps, homing and velocity moves, s of simulated time


@dataclass
class ModuleSpec:
    """Parameters of one simulated module (rad or m). ``home_vel``'s sign sets the homing
    direction (reference §3.2); ``real_min`` is the gripper's real minimum (thesis
    Appendix 1: 1.0 mm); ``not_ok_mask`` chooses which state bits set the short state's
    NOT_OK (reference §5.2, D). ``direction`` (+1/−1) and ``zero_offset`` (rad or m) place
    the module on the simulated link: ``link = zero_offset + direction · module position``
    (the map the host must know, issue 13)."""

    module_id: int
    linear: bool = False
    min_pos: float = -math.pi
    max_pos: float = math.pi
    max_vel: float = 0.66
    max_acc: float = 1.66
    ramp_vel: float = 0.3
    ramp_acc: float = 0.8
    needs_homing: bool = False
    home_pos: float = 0.0
    home_vel: float = -0.02
    initial_pos: float = 0.0
    real_min: float | None = None
    version: int = 0x4638
    serial: int = 0
    max_cur: float = 8.0
    max_delta_pos: float = 0.15
    not_ok_mask: int = int(S.ERROR)
    step_buffering: bool = True
    watchdog_timeout: float = 0.1
    act_config: int = 0
    extra_params: dict[int, float | int] = field(default_factory=dict)
    direction: int = 1
    zero_offset: float = 0.0

    def __post_init__(self) -> None:
        if self.direction not in (1, -1):
            raise ValueError(f"module {self.module_id}: direction must be +1 or -1")

    @property
    def def_config(self) -> int:
        return int(p.Config.LINEAR) if self.linear else 0

    @property
    def setup(self) -> int:
        # PRL firmware 0x4638 reports RESOLVER; encoder modules neither (reference §5.4)
        return int(p.Setup.CAN | (p.Setup.ENCODER if self.needs_homing else p.Setup.RESOLVER))


def thesis_arm_specs(joint_ids: tuple[int, ...] = (1, 2, 3, 4, 5), gripper_id: int | None = 6
                     ) -> list[ModuleSpec]:
    """The thesis's arm: PRL-100, PRL-100, PRL-80, PRL-80, PRL-60 and a PG 70-like gripper.

    The modules' own limits are plausible values from device-facts §1 and §2 (no datasheet
    was found): ±π roll joints, ±2.0 rad pitch joints, 0.66 rad/s, 1.66/1.745 rad/s²; the
    gripper 0 … 68 mm at 0.082 m/s, homing required, real minimum 1.0 mm.
    """
    rotary = [  # (min, max, max_acc)
        (-3.2, 3.2, 1.66), (-2.0, 2.0, 1.66), (-2.0, 2.0, 1.745), (-2.0, 2.0, 1.745),
        (-3.2, 3.2, 1.745),
    ]
    if len(joint_ids) != len(rotary):
        rotary = [rotary[0]] * len(joint_ids)
    specs = [ModuleSpec(module_id=j, min_pos=lo, max_pos=hi, max_vel=0.66, max_acc=acc,
                        serial=1000 + j)
             for j, (lo, hi, acc) in zip(joint_ids, rotary, strict=True)]
    if gripper_id is not None:
        specs.append(ModuleSpec(
            module_id=gripper_id, linear=True, min_pos=0.0, max_pos=0.068, max_vel=0.082,
            max_acc=0.2, ramp_vel=0.04, ramp_acc=0.2, needs_homing=True, home_pos=0.0,
            home_vel=-0.02, initial_pos=0.01, real_min=0.001, serial=2000 + gripper_id,
            max_delta_pos=0.005))
    return specs


class SimModule:
    """State and behaviour of one simulated module (see the module docstring)."""

    def __init__(self, spec: ModuleSpec, now: float = 0.0) -> None:
        self.spec = spec
        self.id = spec.module_id
        self.flash_writes = 0
        self.forbidden: list[bytes] = []
        self.power_cycle(now, keep_position=False)

    # -- power-on state --------------------------------------------------------------------

    def power_cycle(self, now: float, keep_position: bool = True) -> None:
        """Switch the module off and on: all faults cleared, HOME lost if it needs homing."""
        s = self.spec
        self.x = self.x if keep_position else s.initial_pos
        self.v = 0.0
        self.t = now
        self.word = S.RAMP_END | (0 if s.needs_homing else S.HOME)
        self.mode = "idle"
        self.target = self.x
        self.step: tuple[float, float] | None = None  # (velocity, target)
        self.buffered: tuple[float, float] | None = None  # (target, duration)
        self.pending: tuple[int, float, float | None] | None = None  # sync-motion queue
        self.vel_cmd = 0.0
        self.below_min_target = False
        self.act_config = s.act_config
        self.ramp_vel = s.ramp_vel
        self.ramp_acc = s.ramp_acc
        self.min_pos, self.max_pos = s.min_pos, s.max_pos
        self.max_vel, self.max_acc = s.max_vel, s.max_acc
        self.max_cur, self.max_delta_pos = s.max_cur, s.max_delta_pos
        self.last_watchdog = now
        self.saved_pos = 0.0

    # -- faults ----------------------------------------------------------------------------

    @property
    def faulted(self) -> bool:
        return bool(self.word & (S.ERROR | S.HALT))

    def _stop(self) -> None:
        self.v = 0.0
        self.mode = "idle"
        self.step = None
        self.buffered = None
        self.pending = None
        self.word &= ~_MOTION_BITS

    def emergency_stop(self, bits: int = 0) -> None:
        """Automatic emergency stop: halt with ERROR and ``bits`` (reference §5.1)."""
        self._stop()
        self.word |= S.HALT | S.ERROR | int(bits)
        if bits & _POWER_CYCLE_BITS or bits & S.POW_VOLT_ERR:
            self.word |= S.POWERFAULT

    def inject_fault(self, bits: int = int(S.TOW_ERROR)) -> None:
        """Fault injection: the module enters an error state with ``bits``."""
        self.emergency_stop(bits)

    def reset(self) -> None:
        """RESET (reference §5.1): clears resettable faults; power-cycle faults stay."""
        self._stop()  # ASSUMPTION: drops a command queued under SYNC_MOTION
        self.word |= S.RAMP_END
        if self.word & _POWER_CYCLE_BITS:
            self.word |= S.ERROR | S.POWERFAULT
            return
        self.word &= ~_RESETTABLE

    # -- dynamics --------------------------------------------------------------------------

    def advance(self, now: float) -> None:
        """Integrate the motion from the last time to ``now``."""
        if now <= self.t:
            return
        if self.act_config & _WATCHDOG_ENABLE and \
                now - self.last_watchdog > self.spec.watchdog_timeout and not self.faulted:
            # U: the watchdog's reaction is unknown (reference §6.4); the simulator halts
            self.emergency_stop()
        if self.mode == "idle":
            self.t = now
            return
        while self.t < now and self.mode != "idle":
            if self.mode == "step":
                self._step_segment(now)
                continue
            h = min(_SUBSTEP, now - self.t)
            self._substep(h)
            self.t += h
        self.t = now

    def _step_segment(self, now: float) -> None:
        """A step move is a constant velocity to its target: advance in closed form to the
        target (then the buffered step starts at that very moment) or to ``now``."""
        assert self.step is not None
        vel, target = self.step
        x0 = self.x
        reach = (target - x0) / vel
        if self.t + reach <= now:
            self.t += max(reach, 0.0)
            self._step_reached(target)
        else:
            self.x = x0 + vel * (now - self.t)
            self.v = vel
            self.t = now
        self._check_limits(x0)

    def _step_reached(self, target: float) -> None:
        self.x = target
        self.step = None
        if self.buffered is not None:
            tgt, dur = self.buffered
            self.buffered = None
            self.word &= ~S.FULLBUFFER
            self._start_step(tgt, dur)
        else:
            self.mode = "idle"
            self.v = 0.0
            self.word &= ~_MOTION_BITS
            self.word |= S.RAMP_END

    def _substep(self, h: float) -> None:
        x0 = self.x
        if self.mode == "ramp":
            self._ramp_substep(h, min(self.ramp_vel, self.max_vel),
                               min(self.ramp_acc, self.max_acc))
        elif self.mode == "home":
            self._ramp_substep(h, abs(self.spec.home_vel) or 0.01, self.max_acc)
            if self.mode == "idle":
                self.x = self.spec.home_pos
                self.word |= S.HOME | S.RAMP_END
        elif self.mode == "vel":
            dv = self.vel_cmd - self.v
            step = self.max_acc * h
            self.v += max(-step, min(step, dv))
            self.x += self.v * h
            self.word |= S.MOTION
            self.word &= ~S.RAMP_END
            if self.v == 0.0 and self.vel_cmd == 0.0:
                self.mode = "idle"
                self.word &= ~_MOTION_BITS
                self.word |= S.RAMP_END
        self._check_limits(x0)

    def _ramp_substep(self, h: float, vmax: float, amax: float) -> None:
        d = self.target - self.x
        if abs(d) < 1e-9 and abs(self.v) < amax * h:
            self._ramp_done()
            return
        s = 1.0 if d > 0 else -1.0
        v_brake = math.sqrt(2.0 * amax * abs(d))
        desired = s * min(vmax, v_brake)
        if abs(desired) < abs(self.v) or desired * self.v < 0:
            # decelerate: follow the braking curve (or reverse at amax if moving away)
            nv = desired if desired * self.v >= 0 else self.v + s * amax * h
            bits = S.RAMP_DEC
        elif abs(desired) > abs(self.v):
            nv = self.v + s * amax * h
            nv = s * min(abs(nv), abs(desired))
            bits = S.RAMP_ACC
        else:
            nv = desired
            bits = S.RAMP_STEADY
        nx = self.x + 0.5 * (self.v + nv) * h
        self.word &= ~(S.RAMP_ACC | S.RAMP_STEADY | S.RAMP_DEC | S.RAMP_END)
        self.word |= S.MOTION | bits
        if (self.target - nx) * s <= 0:
            self.x = self.target
            self._ramp_done()
            return
        self.x, self.v = nx, nv

    def _ramp_done(self) -> None:
        self.x = self.target
        self.v = 0.0
        self.mode = "idle"
        self.word &= ~_MOTION_BITS
        self.word |= S.RAMP_END

    def _check_limits(self, x0: float) -> None:
        s = self.spec
        if s.real_min is not None and self.below_min_target and self.x < s.real_min:
            # thesis Appendix 1: below 1.0 mm the gripper errors and may need a power cycle
            self.x = max(self.x, s.real_min - 1e-4)
            self.emergency_stop(int(S.POW_INTEGRALERR))
            return
        if self.mode == "home" or (s.needs_homing and not self.word & S.HOME):
            return
        if self.x < self.min_pos or self.x > self.max_pos:
            self.x = min(max(self.x, self.min_pos), self.max_pos)
            self.emergency_stop(int(S.BEYOND_SOFT))

    def _start_step(self, target: float, duration: float) -> None:
        vel = (target - self.x) / duration if duration > 0 else 0.0
        if abs(vel) > self.max_vel:
            vel = math.copysign(self.max_vel, vel)
        self.word &= ~(S.RAMP_END | S.RAMP_ACC | S.RAMP_STEADY | S.RAMP_DEC)
        if vel == 0.0 or target == self.x:
            self.x = target
            self.mode = "idle"
            self.word &= ~_MOTION_BITS
            self.word |= S.RAMP_END
            return
        self.mode = "step"
        self.step = (vel, target)
        self.word |= S.MOTION | S.INPROGRESS

    def _execute(self, motion: int, value: float, t: float | None) -> None:
        base = motion - p.EXTENDED_OFFSET if p.is_extended(motion) else motion
        if self.spec.needs_homing and not self.word & S.HOME:
            self.emergency_stop()  # U: motion before homing is refused with ERROR
            return
        if base in (p.Motion.FRAMP, p.Motion.FSTEP):
            self.below_min_target = (self.spec.real_min is not None
                                     and value < self.spec.real_min)
        if base == p.Motion.FRAMP:
            self.step = None
            self.buffered = None
            self.word &= ~(S.INPROGRESS | S.FULLBUFFER | S.RAMP_END)
            self.mode = "ramp"
            self.target = value
            if value != self.x:
                self.word |= S.MOTION | S.RAMP_ACC
        elif base == p.Motion.FSTEP:
            assert t is not None
            if self.mode == "step" and self.spec.step_buffering:
                self.buffered = (value, t)
                self.word |= S.FULLBUFFER
            else:
                self._start_step(value, t)
        elif base == p.Motion.FVEL:
            self.step = None
            self.buffered = None
            self.word &= ~(S.INPROGRESS | S.FULLBUFFER)
            self.mode = "vel"
            self.vel_cmd = max(-self.max_vel, min(self.max_vel, value))
            if self.vel_cmd != 0.0 or self.v != 0.0:
                self.word |= S.MOTION
                self.word &= ~S.RAMP_END
        # FCUR and the increment motions are acknowledged but not simulated

    def start_motion(self) -> None:
        """STARTMOVE broadcast: run the command queued under SYNC_MOTION (reference §4.3)."""
        if self.pending is not None and not self.faulted:
            motion, value, t = self.pending
            self.pending = None
            self._execute(motion, value, t)

    # -- parameters ------------------------------------------------------------------------

    def get_value(self, param: int) -> float | int | tuple[float, int, int] | None:
        """Value of a readable parameter, or None for one the simulator does not know."""
        s = self.spec
        values: dict[int, float | int] = {
            p.Param.DEF_HOMEOFFSET: 0.0, p.Param.DEF_GEARRATIO: 160.0,
            p.Param.DEF_LINEARRATIO: 0.0 if not s.linear else 0.001,
            p.Param.DEF_MINPOS: s.min_pos, p.Param.DEF_MAXPOS: s.max_pos,
            p.Param.DEF_MAXDELTAPOS: s.max_delta_pos, p.Param.DEF_MAXVEL: s.max_vel,
            p.Param.DEF_MAXACC: s.max_acc, p.Param.DEF_MAXCUR: s.max_cur,
            p.Param.DEF_HOMEVEL: s.home_vel, p.Param.DEF_HOMEACC: s.max_acc,
            p.Param.DEF_SERIALNO: s.serial, p.Param.DEF_CONFIG: s.def_config,
            p.Param.DEF_INCPERTURN: 4096, p.Param.DEF_VERSION: s.version,
            p.Param.DEF_ADDRESS: self.id, p.Param.DEF_CANBAUDRATE: 3,
            p.Param.ACT_DIODATA: 0, p.Param.ACT_STATE: int(self.word),
            p.Param.ACT_CONFIG: self.act_config, p.Param.ACT_FPOS: self.x,
            p.Param.ACT_FDELTAPOS: 0.0, p.Param.ACT_FMAXDELTAPOS: self.max_delta_pos,
            p.Param.ACT_FVEL: self.v, p.Param.ACT_FIPOLVEL: self.v,
            p.Param.ACT_FMINPOS: self.min_pos, p.Param.ACT_FMAXPOS: self.max_pos,
            p.Param.ACT_FMAXVEL: self.max_vel, p.Param.ACT_FMAXACC: self.max_acc,
            p.Param.ACT_FMAXCUR: self.max_cur, p.Param.ACT_FCUR: 0.0,
            p.Param.TARGET_POS: self.target, p.Param.ACT_FRAMPVEL: self.ramp_vel,
            p.Param.ACT_FRAMPACC: self.ramp_acc, p.Param.DEF_BURNCOUNT: self.flash_writes,
            p.Param.DEF_SETUP: s.setup, p.Param.ACT_FSAVEPOS: self.saved_pos,
            **s.extra_params,
        }
        if param == p.Param.ACT_FPOSSTATEDIO:
            if not p.supports_pos_state_dio(s.version):
                return None
            return (self.x, self.short_state(), 0)
        if param == p.Param.DEF_SETUP and not p.supports_setup_word(s.version):
            return None
        return values.get(param)

    def link_position(self) -> float:
        """Where the simulated link is, in the model's coordinates (``ModuleSpec.direction``
        and ``zero_offset``): what an observer of the arm would measure."""
        return self.spec.zero_offset + self.spec.direction * self.x

    def short_state(self) -> int:
        return p.state_to_short(int(self.word), self.spec.not_ok_mask)

    _WRITABLE: ClassVar[dict[int, str]] = {
        p.Param.ACT_CONFIG: "act_config", p.Param.ACT_FRAMPVEL: "ramp_vel",
        p.Param.ACT_FRAMPACC: "ramp_acc", p.Param.ACT_FMINPOS: "min_pos",
        p.Param.ACT_FMAXPOS: "max_pos", p.Param.ACT_FMAXVEL: "max_vel",
        p.Param.ACT_FMAXACC: "max_acc", p.Param.ACT_FMAXCUR: "max_cur",
        p.Param.ACT_FMAXDELTAPOS: "max_delta_pos",
    }

    def _set(self, param: int, payload: bytes) -> bool:
        attr = self._WRITABLE.get(param)
        if attr is None:
            if param in p.PARAM_TYPES and param <= p.Param.DEF_CANBAUDRATE:
                self.forbidden.append(bytes((p.Cmd.SET_PARAM, param)) + payload)
            return False
        fmt = "<" + p.PARAM_TYPES[param]
        if len(payload) < struct.calcsize(fmt):
            return False
        (value,) = struct.unpack_from(fmt, payload)
        if isinstance(value, float) and not math.isfinite(value):
            return False
        setattr(self, attr, value)
        return True

    # -- the protocol ----------------------------------------------------------------------

    def handle(self, data: bytes, now: float) -> bytes | None:
        """Process one unicast request (to ``0x0E0+id`` or ``0x0C0+id``) and return the
        reply data for ``0x0A0+id`` (reference §2, §6.2), or None for no reply."""
        self.advance(now)
        if not data:
            return None
        cmd = data[0]
        if cmd in (p.Cmd.RESET, p.Cmd.HOME, p.Cmd.HALT, p.Cmd.RECALC_PID, p.Cmd.WATCHDOG,
                   p.Cmd.SAVE_PARAMS):
            # ASSUMPTION for WATCHDOG (07) and SAVE_PARAMS (10): unicast, they are answered
            # with a one-byte echo like RESET/HOME/HALT (no source shows their reply)
            self._bare(cmd, now)
            return bytes((cmd,))
        if cmd == p.Cmd.GET_PARAM and len(data) >= 2:
            value = self.get_value(data[1])
            if value is None:
                return None  # ASSUMPTION: an unknown/unsupported GET is not answered
            fmt = "<" + p.PARAM_TYPES[data[1]]
            args = value if isinstance(value, tuple) else (value,)
            if "f" not in fmt:
                args = tuple(int(a) & ((1 << (8 * struct.calcsize("<" + c))) - 1)
                             if c.isupper() else int(a) for a, c in zip(args, fmt[1:], strict=True))
            return bytes(data[:2]) + struct.pack(fmt, *args)
        if cmd == p.Cmd.SET_PARAM and len(data) >= 3:
            ok = self._set(data[1], bytes(data[2:]))
            # ASSUMPTION: a refused SET is answered 08 pp 00 (no source says how)
            return bytes((p.Cmd.SET_PARAM, data[1], p.ACK_OK if ok else 0x00))
        if cmd == p.Cmd.SET_MOVE and len(data) >= 6:
            return self._move(bytes(data), now)
        return None

    def _bare(self, cmd: int, now: float) -> None:
        if cmd == p.Cmd.RESET:
            self.reset()
        elif cmd == p.Cmd.HOME:
            if self.faulted:
                return
            if self.spec.needs_homing:
                self.word &= ~(S.HOME | S.RAMP_END)
                self.mode = "home"
                self.target = self.spec.home_pos
                self.word |= S.MOTION
            else:
                self.word |= S.HOME
        elif cmd == p.Cmd.HALT:
            self._stop()  # ASSUMPTION: drops a command queued under SYNC_MOTION
            self.word |= S.HALT  # ASSUMPTION: HALT without ERROR
        elif cmd == p.Cmd.WATCHDOG:
            self.last_watchdog = now
        elif cmd == p.Cmd.SAVE_PARAMS:
            self.flash_writes += 1
            self.forbidden.append(bytes((cmd,)))

    def _move(self, data: bytes, now: float) -> bytes | None:
        motion = data[1]
        base = motion - p.EXTENDED_OFFSET if p.is_extended(motion) else motion
        if base in (p.Motion.FSTEP, p.Motion.ISTEP):
            if len(data) < 8:
                return None
            value, ms = struct.unpack_from("<fH", data, 2)
            t: float | None = ms / 1000.0
        else:
            (value,) = struct.unpack_from("<f", data, 2)
            t = None
        x_before = self.x
        if not self.faulted and math.isfinite(value):
            if self.act_config & _SYNC_MOTION:
                self.pending = (motion, value, t)
            else:
                self._execute(motion, value, t)
        if p.is_extended(motion):
            return bytes((p.Cmd.SET_MOVE, motion)) + struct.pack(
                "<fBB", x_before, self.short_state(), 0)
        return bytes((p.Cmd.SET_MOVE, motion, p.ACK_OK))

    def handle_broadcast(self, data: bytes, now: float) -> None:
        """Process a 0x100 broadcast (no reply, reference §2.1); DLC 1 or 2 accepted."""
        self.advance(now)
        if not data:
            return
        cmd = data[0]
        if cmd in (p.Cmd.RESET, p.Cmd.HOME, p.Cmd.HALT, p.Cmd.WATCHDOG):
            self._bare(cmd, now)
        elif cmd == p.Cmd.START_MOVE:
            self.start_motion()
        elif cmd == p.Cmd.SAVE_POS:
            self.saved_pos = self.x
        elif cmd == p.CMD_BAUDRATE_ALL:
            self.forbidden.append(bytes(data))
