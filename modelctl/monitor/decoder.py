"""What the bus commands: per joint module, the latest commanded motion, decoded from frames.

:class:`CommandDecoder` reads every frame a python-can bus delivers (host requests on
``0x0E0 + id``, module replies on ``0x0A0 + id``, broadcasts on ``0x100``; protocol reference
§1, §2, §4, §6) and keeps, per watched module:

- the commanded motion: a step ``0B 06/10 <f32 pos> <u16 ms>`` (target and step time), a
  ramp / position move ``0B 04/0E <f32 pos>`` (target; its speed is the ramp velocity the
  bus set with ``08 4F <f32>`` or read back with ``0A 4F``, if seen), a velocity move
  ``0B 07/11 <f32 v>`` ("velocity mode"), or a motion it cannot judge (current, increments);
- the position the module reported: the extended motion ACK ``0B mm <f32 pos-before> <short>
  <dio>`` (the position when the module accepted the command, reference §6.2) and the
  position reads ``0A 3C <f32>`` / ``0A 62 <f32> <short> <dio>``;
- halts and resets (unicast ``02``/``00``, broadcast ``02``/``00`` on 0x100): after HALT a
  module accepts no motion until RESET (reference §9.3, C), so motion frames to a halted
  module are counted (:attr:`ignored_while_halted`) but not taken as commands;
- whether the module runs synchronised motion (``SYNC_MOTION`` in ``ACT_CONFIG`` 0x39, from
  ``08 39 <u32>`` writes and ``0A 39`` replies, reference §4.3).

When is a command complete (:meth:`decode` returns True)? A module without sync motion
moves as soon as it gets a motion frame, so that frame completes a command. Modules with
sync motion start together on the start broadcast ``0F``; their command is complete when
every sync module has a new motion frame (the driver then still collects the ACKs before
it broadcasts ``0F``, which gives the monitor time to halt before the motion starts), or at
the ``0F`` itself if some of them got none. A module whose sync state was never seen on the
bus is treated as without sync motion (judged at its frame: earliest, so safest). The
positions are module values; the monitor maps them to model joint values.
"""

from __future__ import annotations

import math
import struct
from collections.abc import Sequence
from enum import IntEnum

from hardware.powercube import protocol as p

_F32 = struct.Struct("<f").unpack_from
_STEP = struct.Struct("<fH").unpack_from
_U32 = struct.Struct("<I").unpack_from
_NAN = math.nan


class Mode(IntEnum):
    """The kind of the latest command of a module."""

    NONE = 0  # no motion command since the last reset (the module holds its position)
    STEP = 1  # FSTEP / FSTEP_EXT: target in a given time
    RAMP = 2  # FRAMP / FRAMP_EXT: target at the ramp velocity
    VELOCITY = 3  # FVEL / FVEL_EXT: keeps moving until the next command
    UNJUDGEABLE = 4  # current or increment motions: no position target the monitor knows


_MOTION_MODE = {
    p.Motion.FSTEP: Mode.STEP, p.Motion.FRAMP: Mode.RAMP, p.Motion.FVEL: Mode.VELOCITY,
    p.Motion.FCUR: Mode.UNJUDGEABLE, p.Motion.IRAMP: Mode.UNJUDGEABLE,
    p.Motion.ISTEP: Mode.UNJUDGEABLE, p.Motion.IVEL: Mode.UNJUDGEABLE,
    p.Motion.ICUR: Mode.UNJUDGEABLE,
}
#: per motion byte 0…255: its mode (an extended id as its base id), None if no motion
_MODE_OF = tuple(_MOTION_MODE.get(m - p.EXTENDED_OFFSET if p.is_extended(m) else m)
                 for m in range(256))
_EXTENDED = tuple(p.is_extended(m) for m in range(256))
# the protocol's constants as plain ints: every frame compares against them
_ID_ALL, _ID_BASE_MASK = int(p.ID_ALL), int(p.ID_BASE_MASK)
_ID_PUT, _ID_ACK, _ID_GET = int(p.ID_PUT), int(p.ID_ACK), int(p.ID_GET)
_SET_MOVE, _GET_PARAM, _SET_PARAM = int(p.Cmd.SET_MOVE), int(p.Cmd.GET_PARAM), int(p.Cmd.SET_PARAM)
_START_MOVE, _HALT, _RESET = int(p.Cmd.START_MOVE), int(p.Cmd.HALT), int(p.Cmd.RESET)
_POSITION_READS = (int(p.Param.ACT_FPOS), int(p.Param.ACT_FPOSSTATEDIO))
_STEP_MODE, _RAMP_MODE, _VELOCITY_MODE = Mode.STEP, Mode.RAMP, Mode.VELOCITY


class CommandDecoder:
    """Per-module commanded state from the frames of one bus (see the module docstring).

    The per-module values are plain lists indexed like ``joint_ids`` (module ids 1…31);
    frames of other modules are counted in :attr:`foreign` and otherwise ignored.
    """

    def __init__(self, joint_ids: Sequence[int]) -> None:
        ids = tuple(int(j) for j in joint_ids)
        if not ids:
            raise ValueError("the monitor needs at least one joint module id")
        for j in ids:
            p.check_module_id(j)
        if len(set(ids)) != len(ids):
            raise ValueError(f"joint module ids {list(ids)} contain duplicates")
        self.joint_ids = ids
        n = self.n = len(ids)
        self._index = [-1] * 32
        for i, j in enumerate(ids):
            self._index[j] = i
        #: commanded target position (module units) of STEP/RAMP, NaN if none
        self.target = [_NAN] * n
        #: step time of the latest STEP (s)
        self.step_time = [_NAN] * n
        #: commanded velocity of the latest VELOCITY command (module units/s)
        self.velocity = [0.0] * n
        self.mode = [Mode.NONE] * n
        #: motion id (byte 1) of the latest command
        self.motion = [0] * n
        #: last position the module reported (ACK or position read), NaN if none
        self.measured = [_NAN] * n
        #: bus time (s) of the frame that brought ``measured``, and of the latest command
        self.measured_time = [_NAN] * n
        self.command_time = [_NAN] * n
        #: bus time of the frame being decoded
        self.now = 0.0
        #: the last ACK answered the latest command (so ``measured`` is where it started)
        self.ack_fresh = [False] * n
        #: target of the module at the last judgement (the velocity reference), NaN if none
        self.judged = [_NAN] * n
        #: a command arrived since the last judgement
        self.fresh = [False] * n
        self.halted = [False] * n
        #: SYNC_MOTION as seen on the bus; None: never seen
        self.sync: list[bool | None] = [None] * n
        #: ramp velocity set or read on the bus (module units/s), NaN if never seen
        self.ramp_vel = [_NAN] * n
        self.frames = 0
        self.commands = 0
        self.starts = 0
        self.halts = 0
        self.resets = 0
        self.foreign = 0
        self.malformed = 0
        self.ignored_while_halted = 0
        #: index of the module of the latest command (or -1)
        self.last = -1
        # the commanded position of each module but for velocity mode's advance: the
        # target of a step or ramp, else the measured position (kept by every change)
        self._pos = [_NAN] * n
        self._positions = [_NAN] * n

    # -- frames ------------------------------------------------------------------------------

    def decode(self, arb: int, data: bytes | bytearray, t: float = 0.0) -> bool:
        """Take one standard data frame received at bus time ``t`` (s); True when a complete
        command is now on the bus (see the module docstring) and the commanded
        configuration should be judged."""
        self.frames += 1
        self.now = t
        if arb == _ID_ALL:
            return self._broadcast(data)
        base = arb & _ID_BASE_MASK
        i = self._index[arb - base] if arb - base < 32 else -1
        if base == _ID_PUT:
            if i < 0:
                self.foreign += 1
                return False
            return self._request(i, data)
        if base == _ID_ACK:
            if i < 0:
                self.foreign += 1
            else:
                self._reply(i, data)
            return False
        if base != _ID_GET:
            self.foreign += 1
        return False

    def _broadcast(self, data: bytes | bytearray) -> bool:
        if not data:
            self.malformed += 1
            return False
        cmd = data[0]
        if cmd == _START_MOVE:
            self.starts += 1
            return any(self.fresh)
        if cmd == _HALT:
            self.halts += 1
            for i in range(self.n):
                self._halt(i)
        elif cmd == _RESET:
            self.resets += 1
            for i in range(self.n):
                self._reset(i)
        return False

    def _request(self, i: int, data: bytes | bytearray) -> bool:
        if not data:
            self.malformed += 1
            return False
        cmd = data[0]
        size = len(data)
        if cmd == _SET_MOVE:
            if size < 6:
                self.malformed += 1
                return False
            return self._motion(i, data)
        if cmd == _HALT and size == 1:
            self.halts += 1
            self._halt(i)
        elif cmd == _RESET and size == 1:
            self.resets += 1
            self._reset(i)
        elif cmd == _SET_PARAM and size >= 3:
            self._param(i, data[1], data, 2)
        return False

    def _motion(self, i: int, data: bytes | bytearray) -> bool:
        motion = data[1]
        mode = _MODE_OF[motion]
        if mode is None:
            self.malformed += 1
            return False
        if self.halted[i]:
            self.ignored_while_halted += 1
            return False
        if mode is _STEP_MODE:
            if len(data) < 8:
                self.malformed += 1
                return False
            pos, ms = _STEP(data, 2)
            self.target[i] = self._pos[i] = pos
            self.step_time[i] = ms / 1000.0
        elif mode is _RAMP_MODE:
            self.target[i] = self._pos[i] = _F32(data, 2)[0]
        else:
            if mode is _VELOCITY_MODE:
                self.velocity[i] = _F32(data, 2)[0]
            self._pos[i] = self.measured[i]
        self.mode[i] = mode
        self.command_time[i] = self.now
        self.motion[i] = motion
        self.ack_fresh[i] = False
        self.fresh[i] = True
        self.commands += 1
        self.last = i
        if self.sync[i]:
            # complete once every sync module has a new command (before the 0F)
            return all(self.fresh[k] for k in range(self.n) if self.sync[k])
        return True

    def _reply(self, i: int, data: bytes | bytearray) -> None:
        size = len(data)
        if size < 2:
            return
        cmd = data[0]
        if cmd == _SET_MOVE and size >= 8 and _EXTENDED[data[1]]:
            self._measure(i, _F32(data, 2)[0])
            if data[1] == self.motion[i]:
                self.ack_fresh[i] = True
        elif cmd == _GET_PARAM:
            param = data[1]
            if param in _POSITION_READS and size >= 6:
                self._measure(i, _F32(data, 2)[0])
            else:
                self._param(i, param, data, 2)

    def _measure(self, i: int, position: float) -> None:
        self.measured[i] = position
        self.measured_time[i] = self.now
        mode = self.mode[i]
        if mode is not _STEP_MODE and mode is not _RAMP_MODE:
            self._pos[i] = position

    def _param(self, i: int, param: int, data: bytes | bytearray, at: int) -> None:
        if param == p.Param.ACT_CONFIG and len(data) >= at + 4:
            self.sync[i] = bool(_U32(data, at)[0] & p.Config.SYNC_MOTION)
        elif param == p.Param.ACT_FRAMPVEL and len(data) >= at + 4:
            self.ramp_vel[i] = _F32(data, at)[0]

    def _halt(self, i: int) -> None:
        self.halted[i] = True
        self._stop(i)

    def _reset(self, i: int) -> None:
        # RESET stops motion and clears HALT (reference §5.1)
        self.halted[i] = False
        self._stop(i)

    def _stop(self, i: int) -> None:
        # the module stops where it is: its configuration is its measured position
        self.mode[i] = Mode.NONE
        self.target[i] = _NAN
        self.judged[i] = _NAN
        self.fresh[i] = False
        self.velocity[i] = 0.0
        self._pos[i] = self.measured[i]

    # -- the commanded configuration ----------------------------------------------------------

    def halt_all(self) -> None:
        """Record a HALT broadcast this node sent itself (a bus does not echo own frames)."""
        self.halts += 1
        for i in range(self.n):
            self._halt(i)

    def position(self, i: int, at: float, horizon: float = 0.0) -> float:
        """Commanded position of module ``i`` at bus time ``at`` + ``horizon``: its target
        (step, ramp); in velocity mode the last reported position advanced at the
        commanded velocity from the later of the report and the command to ``at`` +
        ``horizon``; otherwise (stopped) the last reported position; NaN if unknown."""
        mode = self.mode[i]
        if mode is Mode.STEP or mode is Mode.RAMP:
            return self.target[i]
        m = self.measured[i]
        if mode is Mode.VELOCITY:
            since = max(self.measured_time[i], self.command_time[i])
            return m + self.velocity[i] * (max(0.0, at - since) + horizon)
        return m

    def positions(self, at: float, horizon: float = 0.0) -> list[float] | None:
        """:meth:`position` of every module (a reused list: copy it to keep it), or None
        if one is unknown."""
        out = self._pos
        if _VELOCITY_MODE in self.mode:
            out = self._positions
            out[:] = [self.position(i, at, horizon) for i in range(self.n)]
        if any(map(math.isnan, out)):
            return None
        return out

    def mark_judged(self, fresh: Sequence[int] | None = None) -> None:
        """The current commands have been judged: they become the velocity reference.
        ``fresh``: the indices of the modules with a new command, if the caller has them."""
        is_fresh, mode = self.fresh, self.mode
        for i in range(self.n) if fresh is None else fresh:
            if is_fresh[i]:
                is_fresh[i] = False
                if mode[i] is Mode.STEP or mode[i] is Mode.RAMP:
                    self.judged[i] = self.target[i]
