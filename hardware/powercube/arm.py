"""``PowerCubeArm``: the control loop's Arm seam over the PowerCube driver.

The loop (a later issue) uses only: :meth:`PowerCubeArm.start`, :meth:`~PowerCubeArm.read`,
:meth:`~PowerCubeArm.send`, :meth:`~PowerCubeArm.halt`, :attr:`~PowerCubeArm.gripper`
(with :meth:`Gripper.cut`) and :meth:`~PowerCubeArm.close`. Defaults are the thesis's arm:
joints 1–5 (PRL-100, PRL-100, PRL-80, PRL-80, PRL-60), gripper 6, ``"ESD:2,1000"``
(thesis Appendix 1), host limits from device-facts §6.1.
"""

from __future__ import annotations

import logging
import math
from collections.abc import Mapping
from dataclasses import dataclass, field
from typing import Any

import can
import numpy as np

from ..jointmap import JointMap
from . import protocol as p
from .cyclic import CyclicStep
from .driver import DriverOptions, Limits, PowerCube
from .errors import CommandError, ModuleFault, NeedsPowerCycle, PowerCubeError
from .gripper import Gripper
from .initstring import bus_config

log = logging.getLogger(__name__)

#: Host limits of the thesis's arm, device-facts §6.1 (J1 … J5), with the 0.01 rad margin
#: inside the hard limits that §6.1 suggests.
THESIS_JOINT_LIMITS: tuple[Limits, ...] = (
    Limits(-3.1316, 3.1316, 0.42, 1.66),
    Limits(-1.96, 1.96, 0.42, 1.66),
    Limits(-1.96, 1.96, 0.44, 1.745),
    Limits(-1.96, 1.96, 0.44, 1.745),
    Limits(-3.1316, 3.1316, 0.44, 1.745),
)
#: Gripper: total opening 1.0 … 60.0 mm (thesis Appendix 1), 0.082 m/s opening speed
#: (2 × 0.041 m/s per finger) and 0.2 m/s² (device-facts §2).
THESIS_GRIPPER_LIMITS = Limits(0.001, 0.060, 0.082, 0.2)


#: every short state byte as its flag value, built once (the cyclic command returns one per
#: joint per cycle; constructing an IntFlag costs microseconds)
_SHORT_STATES: tuple[p.ShortState, ...] = tuple(p.ShortState(b) for b in range(256))


@dataclass(frozen=True)
class ArmConfig:
    """How :class:`PowerCubeArm` opens and prepares the arm. ``init`` is a vendor init
    string or a python-can configuration (protocol reference §7). ``sync_motion``: clear
    SYNC_MOTION on every module (False, the default: the IPA driver removed setSyncMotion
    from its start-up and recovery, the KTH driver has it commented out), set it as thesis
    Appendix 1 does for its synchronised move (True; the driver then tracks queued moves),
    or leave it as read (None). ``rate_hz`` is the loop rate the bus budget is checked
    against. ``joint_limits`` are in the model's coordinates; ``joint_map`` (default: the
    identity) converts between model joint values and module positions, in
    :class:`PowerCubeArm` only. At start the modules' own limits, converted through the map,
    must contain ``joint_limits`` (within ``limit_tolerance``) and allow their velocity, or
    start-up stops naming the joint."""

    init: str | Mapping[str, Any] = "ESD:2,1000"
    joint_ids: tuple[int, ...] = (1, 2, 3, 4, 5)
    gripper_id: int | None = 6
    joint_limits: tuple[Limits, ...] = THESIS_JOINT_LIMITS
    gripper_limits: Limits = THESIS_GRIPPER_LIMITS
    rate_hz: float = 100.0
    horizon: float = 0.01
    max_dt: float = 0.05
    sync_motion: bool | None = False
    home_joints: bool = False
    gripper_vel: float = 0.04
    gripper_acc: float = 0.2
    cut_close_m: float = 0.001
    cut_open_m: float = 0.060
    reset_retries: int = 3
    reset_retry_wait: float = 1.5
    homing_timeout: float = 15.0
    motion_timeout: float = 30.0
    esd_channels: Mapping[int, str] | None = None
    options: DriverOptions = field(default_factory=DriverOptions)
    joint_map: JointMap | None = None
    limit_tolerance: float = 0.02

    @classmethod
    def from_model_limits(cls, lower: Any, upper: Any, velocity: Any, **kwargs: Any
                          ) -> ArmConfig:
        """Host limits from the model (the URDF and its .toml: one source of truth for
        limits), as plain arrays in model coordinates; the acceleration is left to the
        modules' own limit."""
        lo, hi, vel = (np.asarray(a, dtype=float).ravel() for a in (lower, upper, velocity))
        if not (lo.shape == hi.shape == vel.shape) or not np.isfinite(
                np.concatenate([lo, hi, vel])).all():
            raise CommandError("model limits must be finite arrays of one length (lower, "
                               "upper, velocity)")
        limits = tuple(Limits(float(a), float(b), float(v), 0.0)
                       for a, b, v in zip(lo, hi, vel, strict=True))
        return cls(joint_limits=limits, **kwargs)

    @property
    def map(self) -> JointMap:
        return self.joint_map or JointMap.identity(len(self.joint_ids))

    def __post_init__(self) -> None:
        if self.joint_map is not None and self.joint_map.n != len(self.joint_ids):
            raise CommandError(f"{len(self.joint_ids)} joint ids but a joint map of "
                               f"{self.joint_map.n} joints: give one sign/offset per joint")
        if len(self.joint_limits) != len(self.joint_ids):
            raise CommandError(f"{len(self.joint_ids)} joint ids but {len(self.joint_limits)} "
                               "joint limits: give one Limits per joint")
        if not (math.isfinite(self.rate_hz) and self.rate_hz > 0):
            raise CommandError(f"rate_hz {self.rate_hz!r} must be a positive number")


@dataclass(frozen=True)
class ArmState:
    """Joint positions (rad, shape (n,)), the short state flags of each joint (protocol
    reference §5.2) and the time the replies were complete (the driver's clock,
    ``time.monotonic()`` by default)."""

    t: float
    q: np.ndarray
    flags: tuple[p.ShortState, ...]

    @property
    def ok(self) -> bool:
        """No joint reports NOT_OK."""
        return not any(f & p.ShortState.NOT_OK for f in self.flags)

    @property
    def moving(self) -> bool:
        """Some joint reports MOTION."""
        return any(f & p.ShortState.MOTION for f in self.flags)


class PowerCubeArm:
    """The Arm seam: ``start()``, ``read()``, ``send(q, dt)``, ``halt(reason)``,
    ``gripper``, ``close()``. Pass ``bus`` to use an already open python-can bus."""

    def __init__(self, config: ArmConfig | None = None, *, bus: can.BusABC | None = None,
                 clock: Any = None) -> None:
        self.config = config or ArmConfig()
        self._bus = bus
        #: ``now()``/``sleep(s)`` for motion waits and timestamps (default: wall clock)
        self.clock = clock
        self.driver: PowerCube | None = None
        self._cyclic: CyclicStep | None = None
        self._gripper: Gripper | None = None
        self._use_0x62 = False
        self._map = self.config.map
        self._q_module = np.zeros(len(self.config.joint_ids))

    # -- life cycle ------------------------------------------------------------------------

    def start(self) -> None:
        """Open, reset, read and log limits, home what needs homing, configure (thesis
        Appendix 1 sequence; protocol reference §10)."""
        c = self.config
        ids = list(c.joint_ids) + ([c.gripper_id] if c.gripper_id is not None else [])
        host: dict[int, Limits] = {}
        if c.gripper_id is not None:
            host[c.gripper_id] = c.gripper_limits
        grippers = {c.gripper_id} if c.gripper_id is not None else set()
        if self._bus is not None:
            drv = PowerCube(self._bus, ids, options=c.options, host_limits=host,
                            gripper_ids=grippers,
                            bitrate=_bitrate_of(c.init), clock=self.clock)
        else:
            drv = PowerCube.open(c.init, ids, options=c.options, host_limits=host,
                                 gripper_ids=grippers, esd_channels=c.esd_channels,
                                 clock=self.clock)
        self.driver = drv
        try:
            _refuse_watchdog(drv)
            self._apply_joint_limits(drv)
            drv.rate_warning(c.rate_hz, len(c.joint_ids))
            self._reset_with_retries()
            if c.gripper_id is not None and drv.home_if_needed(c.gripper_id, c.homing_timeout):
                drv.reset(c.gripper_id)  # thesis Appendix 1: reset the gripper after homing
            for j in c.joint_ids:
                if c.home_joints:
                    drv.home_if_needed(j, c.homing_timeout)
                elif not drv.state(j) & p.State.HOME:
                    log.warning("joint module %d reports HOME clear; PRL modules are not homed "
                                "(reference §9.1): set home_joints=True if this one needs it", j)
            if c.sync_motion is not None:
                for m in ids:
                    drv.set_sync_motion(m, c.sync_motion)
            self._use_0x62 = all(p.supports_pos_state_dio(drv.info[j].version)
                                 for j in c.joint_ids)
            self._cyclic = CyclicStep(drv, c.joint_ids, horizon=c.horizon, max_dt=c.max_dt)
            self._cyclic.prime()
            if c.gripper_id is not None:
                self._gripper = Gripper(drv, c.gripper_id, vel=c.gripper_vel, acc=c.gripper_acc,
                                        close_m=c.cut_close_m, open_m=c.cut_open_m,
                                        motion_timeout=c.motion_timeout)
        except BaseException:
            drv.close()
            self.driver = None
            raise

    def _apply_joint_limits(self, drv: PowerCube) -> None:
        """Check the modules' limits, converted to model coordinates through the joint map,
        against the configured (model) limits, then give the driver the configured limits in
        module coordinates. A mismatch beyond ``limit_tolerance`` stops start-up."""
        c, jm, tol = self.config, self._map, self.config.limit_tolerance
        for i, (j, want) in enumerate(zip(c.joint_ids, c.joint_limits, strict=True)):
            mod = drv.info[j].module_limits
            lo, hi = jm.range_to_model(i, mod.min_pos, mod.max_pos)
            if want.min_pos < lo - tol or want.max_pos > hi + tol:
                raise CommandError(
                    f"joint {i + 1} (module {j}): the model allows [{want.min_pos:.4f}, "
                    f"{want.max_pos:.4f}] but the module's own limits, through the joint map "
                    f"(sign {jm.signs[i]:+d}, offset {jm.offsets[i]:g}), are [{lo:.4f}, "
                    f"{hi:.4f}]: fix signs/offsets in the [arm] section (run `modelctl arm "
                    "check-directions`) or the model's limits")
            if want.max_vel > 0 and mod.max_vel > 0 and want.max_vel > mod.max_vel + tol:
                raise CommandError(
                    f"joint {i + 1} (module {j}): the model allows {want.max_vel:g} rad/s but "
                    f"the module only {mod.max_vel:g}: lower the model's velocity limit")
            a, b = jm.range_to_module(i, want.min_pos, want.max_pos)
            drv.set_host_limits(j, Limits(a, b, want.max_vel, want.max_acc))

    def _reset_with_retries(self) -> None:
        """RESET every module, retried as the IPA driver does (3×, 1.5 s apart, reference
        §9.3); power-cycle faults are reported at once."""
        drv = self._drv
        for attempt in range(1, self.config.reset_retries + 1):
            try:
                drv.recover()
                return
            except NeedsPowerCycle:
                raise
            except PowerCubeError as exc:
                if attempt == self.config.reset_retries:
                    raise
                log.warning("reset attempt %d failed (%s); retrying in %.1f s", attempt, exc,
                            self.config.reset_retry_wait)
                drv.clock.sleep(self.config.reset_retry_wait)

    def close(self) -> None:
        """Release the bus. Streamed steps end by themselves within one step time."""
        if self.driver is not None:
            self.driver.close()

    def __enter__(self) -> PowerCubeArm:
        self.start()
        return self

    def __exit__(self, *exc: object) -> None:
        self.close()

    # -- the loop's calls ------------------------------------------------------------------

    @property
    def _drv(self) -> PowerCube:
        if self.driver is None:
            raise PowerCubeError("the arm is not started: call start() first")
        return self.driver

    @property
    def joint_ids(self) -> tuple[int, ...]:
        return self.config.joint_ids

    @property
    def gripper(self) -> Gripper:
        """The gripper (``cut()``, ``move()``); error if the arm has none."""
        if self._gripper is None:
            raise PowerCubeError("this arm has no gripper (gripper_id is None) or is not started")
        return self._gripper

    def read(self) -> ArmState:
        """Joint positions and short states now (GET 0x62 per joint where the firmware has
        it, else 0x3C and 0x27)."""
        drv = self._drv
        ids = self.config.joint_ids
        if self._use_0x62:
            values = drv.get_params([(j, p.Param.ACT_FPOSSTATEDIO) for j in ids])
            m = np.array([v[0] for v in values])
            flags = tuple(p.ShortState(v[1]) for v in values)
        else:
            m = np.array(drv.get_params([(j, p.Param.ACT_FPOS) for j in ids]), dtype=float)
            words = drv.states(ids)
            flags = tuple(p.ShortState(p.state_to_short(int(w))) for w in words)
        return ArmState(drv.clock.now(), self._map.to_model(m, out=m), flags)

    def send(self, q: np.ndarray, dt: float) -> ArmState:
        """One cycle: an extended step command per joint (step time ``dt + horizon``) and
        the start broadcast; returns the state decoded from the ACKs (positions before this
        step). Refused input and every fault halt the arm and raise."""
        cyc = self._cyclic
        if cyc is None:
            raise PowerCubeError("the arm is not started: call start() first")
        if not isinstance(q, np.ndarray) or q.shape != self._q_module.shape:
            cyc.send(q, dt)  # refused there with the reason (wrong shape), arm halted
        self._map.to_module(q, out=self._q_module)
        cyc.send(self._q_module, dt)
        if self._gripper is not None and self._gripper.cutting:
            self._gripper.poll()
        return ArmState(cyc.timestamp, self._map.to_model(cyc.position),
                        tuple(map(_SHORT_STATES.__getitem__, cyc.short_state.tolist())))

    def cut(self) -> None:
        """Start a cut (close the cutter, reopen it) and return at once; :meth:`send`
        advances it every cycle (the Arm seam's tool action)."""
        self.gripper.cut(wait=False)

    @property
    def cutting(self) -> bool:
        """A cut started by :meth:`cut` is still in progress."""
        return self._gripper is not None and self._gripper.cutting

    def halt(self, reason: str) -> None:
        """Halt every module now (HALT broadcast) and refuse motion until :meth:`recover`."""
        self._drv.halt_all(reason)

    def recover(self) -> None:
        """Reset the modules after a halt or fault (raises if a power cycle is needed)."""
        self._drv.recover()

    def move_joints(self, q: np.ndarray, *, timeout: float | None = None) -> None:
        """Synchronised point-to-point ramp move of all joints (thesis Appendix 1: movePos
        per module, startMotionAll, wait until the modules stop moving)."""
        drv = self._drv
        q = np.asarray(q, dtype=float)
        if q.shape != (len(self.config.joint_ids),):
            raise CommandError(f"move_joints needs {len(self.config.joint_ids)} values, got "
                               f"shape {q.shape}")
        m = self._map.to_module(q)
        for j, v in zip(self.config.joint_ids, m, strict=True):
            drv.check_position(j, float(v))
        for j, v in zip(self.config.joint_ids, m, strict=True):
            drv.move_pos(j, float(v))
        drv.start_motion_all()
        drv.wait_motion_end(list(self.config.joint_ids), timeout or self.config.motion_timeout)


def _refuse_watchdog(drv: PowerCube) -> None:
    """A module whose config word has WATCHDOG_ENABLE is refused at start-up: this driver
    does not serve the watchdog (its timeout and reaction are unknown, reference §6.4; the
    step commands already stop a lost host within one step time, §9.7)."""
    for m, info in drv.info.items():
        if info.act_config & p.Config.WATCHDOG_ENABLE:
            raise ModuleFault(
                f"module {m} has WATCHDOG_ENABLE set in its config word (0x{info.act_config:08X})"
                ": this driver does not serve the module watchdog; clear bit 0x01000000 with "
                "the vendor tool before using the arm", m, info.state)


def _bitrate_of(init: str | Mapping[str, Any]) -> int | None:
    try:
        return bus_config(init).bitrate
    except PowerCubeError:
        return None
