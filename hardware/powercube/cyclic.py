"""``CyclicStep``: the control loop's cyclic command (protocol reference §6.5).

One extended step command per joint per cycle plus the start broadcast, the scheme of the
IPA and KTH drivers. It uses the public API of :class:`~.driver.PowerCube` and of its
:class:`~.transport.Transport` only; the driver knows nothing of it (the arm builds it:
``CyclicStep(driver, joints, horizon=..., max_dt=...)``). Its reply deadline is measured on
the wire's clock, :attr:`.transport.Transport.now`, as every deadline of the transport.
"""

from __future__ import annotations

import math
import struct
from collections.abc import Sequence
from typing import NoReturn

import can
import numpy as np

from . import protocol as p
from .driver import PowerCube
from .errors import CommandError, LimitError, PowerCubeError, UnexpectedReply
from .transport import Pending

#: Relative and absolute slack of the velocity check (float32 on the wire, float64 here):
#: a command the guard accepted at exactly the limit passes.
_VEL_TOL = 1e-6
_ABS_TOL = 1e-9
_NOT_OK = int(p.ShortState.NOT_OK)


class CyclicStep:
    """One extended step command per joint per cycle plus the start broadcast (reference
    §6.5, the IPA/KTH scheme).

    ``send(q, dt)`` sends ``0B 10 <q_i> <ms>`` to every joint with step time
    ``min(dt, max_dt) + horizon`` (so a lost host stops the arm after at most one step
    time, §9.7), waits for the extended ACKs (position before the step, short state, DIO),
    then broadcasts ``0F``. The target is ``q`` itself, the configuration the safety guard
    judged: the horizon stretches the time only, it never extrapolates the target (see
    docs/powercube-driver.md, "The cyclic step's horizon", for the measured lag).

    Nothing but ``q`` is ever sent: targets outside the host limits, NaN, a wrong count, a
    bad ``dt``, or a step further than ``max_vel · min(dt, max_dt + horizon)`` from the
    previous command (the guard's velocity rule, or what the module can do in one step time)
    are refused and halt the arm with the reason; nothing is clamped. A move queued under
    SYNC_MOTION by a single-module call is refused too, since the start broadcast would start
    it. Frames, buffers and lookup tables are built once;
    :attr:`position`, :attr:`short_state` and :attr:`dio` are updated in place.
    """

    def __init__(self, driver: PowerCube, joints: Sequence[int], *, horizon: float = 0.01,
                 max_dt: float = 0.05) -> None:
        if not joints:
            raise CommandError("the cyclic command needs at least one joint")
        for j in joints:
            driver.check_module(j)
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
        self._what = tuple(f"step command to module {j}" for j in self.joints)
        lims = [driver.limits_of(j) for j in self.joints]
        self._lo = np.array([lim.min_pos for lim in lims])
        self._hi = np.array([lim.max_pos for lim in lims])
        self._vmax = np.array([lim.max_vel if lim.max_vel > 0 else np.inf for lim in lims])
        self._dmax = np.zeros(n)
        self._abs = np.zeros(n)
        self._delta = np.zeros(n)
        self._cmd = np.zeros(n)
        self.position = np.zeros(n)
        self.short_state = np.zeros(n, dtype=np.uint8)
        self.dio = np.zeros(n, dtype=np.uint8)
        self.timestamp = 0.0
        self.cycles = 0
        self._epoch = -1
        self._motions = -1
        self._unpack = struct.Struct("<fBB").unpack_from
        self._pack = struct.Struct("<fH").pack_into

    def prime(self) -> None:
        """Read the joints' positions; they start the commanded trajectory."""
        values = self.driver.get_params([(j, p.Param.ACT_FPOS) for j in self.joints])
        for i, v in enumerate(values):
            self.position[i] = v
            self._cmd[i] = v
        self._epoch = self.driver.transport.epoch
        self._motions = self._motion_count()

    def _motion_count(self) -> int:
        counts = self.driver.motion_counts
        total = 0
        for j in self.joints:
            total += counts[j]
        return total

    def _refuse(self, exc: PowerCubeError) -> NoReturn:
        self.driver.transport.fail(exc)

    def send(self, q: np.ndarray, dt: float) -> None:
        """One control cycle (see the class docstring). Raises after halting the arm on any
        refused input, missing/wrong ACK or module fault."""
        drv = self.driver
        tr = drv.transport
        drv.check_motion_allowed()
        if drv.has_queued_moves:
            drv.check_start_broadcast((), "the cyclic command")
        if self._epoch != tr.epoch or self._motions != self._motion_count():
            self.prime()  # after a recovery or another motion command: start from here
        if not isinstance(q, np.ndarray) or q.shape != (self.n,):
            shape = getattr(q, "shape", None) or len(q)
            self._refuse(CommandError(
                f"cyclic command needs {self.n} joint values (one per joint {list(self.joints)}), "
                f"got shape {shape}"))
        if not (math.isfinite(dt) and dt > 0):
            self._refuse(CommandError(f"cycle time dt={dt!r} s must be a positive number"))
        if not math.isfinite(float(q.sum())):  # a NaN or an inf makes the sum one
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
        # velocity limit on the commanded trajectory: |q - previous command| <= vmax * dt (the
        # guard's rule), and never more than the module can do within the step time
        np.multiply(self._vmax, min(dt, self.max_dt + self.horizon) * (1.0 + _VEL_TOL),
                    out=self._dmax)
        np.subtract(q, self._cmd, out=self._delta)
        np.abs(self._delta, out=self._abs)
        if (self._abs > self._dmax + _ABS_TOL).any():
            self._refuse_fast(q, dt)
        self._cmd[:] = q
        with tr.lock:
            tr.drain()
            pack = self._pack
            for i, msg in enumerate(self._msgs):
                pack(msg.data, 2, self._cmd[i], t_ms)
                tr.send(msg, self._what[i])
            drv.stats.requests += self.n
            self._collect(t_ms)
            if (self.short_state & _NOT_OK).any():
                for i in range(self.n):
                    if self.short_state[i] & _NOT_OK:
                        drv.check_not_ok(self.joints[i])
            tr.send(self._start, "start-motion broadcast")
        self.cycles += 1

    def _refuse_fast(self, q: np.ndarray, dt: float) -> NoReturn:
        bad = [(j, float(d), float(m)) for j, d, m in
               zip(self.joints, self._delta, self._dmax, strict=True) if abs(d) > m + _ABS_TOL]
        text = ", ".join(f"module {j} {d:+.5f} (allowed ±{m:.5f})" for j, d, m in bad)
        self._refuse(LimitError(
            f"cyclic command moves faster than the velocity limit in dt={dt:g} s: {text}; "
            "the command was not sent (the guard and the driver must use the same limits)"))

    def _accept(self, i: int, d: bytes | bytearray) -> None:
        fail = self.driver.transport.fail
        if len(d) < 8:
            fail(UnexpectedReply(
                f"module {self.joints[i]}: extended step ACK {bytes(d).hex(' ')} has "
                f"{len(d)} bytes, not 8", self.joints[i], "MOVE FSTEP_EXT"))
        pos, short, dio = self._unpack(d, 2)
        if not math.isfinite(pos):
            fail(UnexpectedReply(f"module {self.joints[i]} acknowledged with position "
                                      f"{pos}", self.joints[i], "MOVE FSTEP_EXT"))
        self.position[i] = pos
        self.short_state[i] = short
        self.dio[i] = dio
        self._got[i] = True

    def _collect(self, t_ms: int) -> None:
        drv = self.driver
        tr = drv.transport
        got = self._got
        for i in range(self.n):
            got[i] = False
        pending = self.n
        now = tr.now
        deadline = now() + drv.options.timeout
        recv = tr.recv
        index = self._index
        while pending:
            remaining = deadline - now()
            if remaining <= 0:
                missing = [Pending(self.joints[i], self._msgs[i], bytes(self._msgs[i].data))
                           for i in range(self.n) if not got[i]]
                tr.resync_and_retry(missing)
                for item in missing:
                    self._accept(self._index[item.module], item.reply)  # type: ignore[arg-type]
                break
            msg = recv(remaining)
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
            tr.frame_problem(msg, "waiting for the step ACKs")
        self.timestamp = drv.clock.now()
