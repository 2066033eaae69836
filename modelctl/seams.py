"""The contracts between the parts of one teleoperation cycle (thesis Figure 5.1).

master ──► strategy ──► smoothing ──► guard ──► arm ──► bus

This module is neutral ground: it imports nothing of modelctl, of ``strategies`` or of
``hardware``, so that every part depends on it and on nothing of the others. The
interfaces are :class:`typing.Protocol` classes: a device satisfies one by having the
methods, without importing or subclassing anything (the PowerCube adapter does so).

Units are SI (m, rad, s) everywhere; devices convert at their edge (the Omni's mm).

- :class:`Master` -- ``read() -> MasterState(time, joints, buttons)``.
- :class:`Strategy` -- ``engage(master, slave)`` at the deadman press,
  ``command(master, slave, dt) -> q``.
- :class:`Arm` -- ``start()``, ``read()``, ``send(q, dt)``, ``cut()``, ``halt(reason)``,
  ``close()``.
- :class:`Clock` -- ``now()``, ``sleep_until(t)``, ``lateness(t)``: the one clock the loop
  owns.
- :class:`DeviceError` -- the base of every error a device raises for a fault or a refused
  command; its message is one line naming the problem and what to do.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import Protocol, runtime_checkable

import numpy as np

#: ``MasterState.buttons`` bit of the white stylus button (OpenHaptics HD_DEVICE_BUTTON_2,
#: the near, light-grey one): the deadman. The arm moves only while it is held (§9.1).
DEADMAN = 1 << 1
#: ``MasterState.buttons`` bit of the blue stylus button (HD_DEVICE_BUTTON_1, the far,
#: dark-grey one): cut, i.e. close the wire-cutter and reopen it (§9.1).
CUT = 1 << 0
#: ``MasterState.buttons`` bit of a third button (HD_DEVICE_BUTTON_3, a foot switch or a
#: key): the hybrid strategy's manual mode switch (held = position-speed).
MODE = 1 << 2


class DeviceError(Exception):
    """A device fault or a command refused by a device (bus, driver, master). The message
    is one line that names the device, the problem and the fix."""


@dataclass(slots=True)
class MasterState:
    """One reading of the master device.

    ``time``: when the reading was taken, s, on the loop's clock. ``joints``: the master's
    joint angles, rad, in the device's own convention (the Omni: θ1 … θ6 of thesis §3,
    θ3 the absolute lower-arm angle). ``buttons``: bit mask of :data:`DEADMAN`, :data:`CUT`,
    :data:`MODE`. A master may return the same object from every ``read()`` and overwrite
    it: copy what you keep (:meth:`copy`).
    """

    time: float
    joints: np.ndarray
    buttons: int = 0

    @property
    def deadman(self) -> bool:
        return bool(self.buttons & DEADMAN)

    @property
    def cut(self) -> bool:
        return bool(self.buttons & CUT)

    @property
    def mode(self) -> bool:
        return bool(self.buttons & MODE)

    def copy(self) -> MasterState:
        return MasterState(self.time, self.joints.copy(), self.buttons)


@dataclass(slots=True)
class SlaveState:
    """What a strategy may know of the arm in a cycle.

    ``q``: the measured joint positions (model joint values), ``q_sent``: the last
    configuration the guard let through (where the arm is going), ``clearance``: the
    smallest margin of the obstacle rules (table, self-collision, scene obstacles) at
    ``q_sent``, m (inf when there are none), ``time`` on the loop's clock.
    """

    time: float
    q: np.ndarray
    q_sent: np.ndarray
    clearance: float = float("inf")
    #: joint position limits of the model (lower, upper), rad or m
    lower: np.ndarray = field(default_factory=lambda: np.zeros(0))
    upper: np.ndarray = field(default_factory=lambda: np.zeros(0))


@runtime_checkable
class Master(Protocol):
    """A master device: the Phantom Omni, its simulation, a replayed recording, ..."""

    #: number of joint angles in every reading
    n_joints: int

    def read(self) -> MasterState:
        """The newest reading (never blocks for longer than a bounded time)."""
        ...

    def close(self) -> None:
        ...


@runtime_checkable
class ForceFeedback(Protocol):
    """An optional capability of a :class:`Master`: it renders a force on the operator's
    hand (the Omni's x, y, z). A master without it is used as an input only.

    The device layer decides what is rendered (clamped, rate-limited, zero when the request
    is stale, the deadman released, after :meth:`force_off`, on an error and on close:
    ``hardware.masters.force``); the loop only asks."""

    def render_force(self, force: np.ndarray, t: float) -> None:
        """Ask for ``force`` (3,), N, in the device frame of the stylus tip (the Omni:
        x right, y up, z toward the user), computed at the loop's time ``t``."""
        ...

    def force_off(self, reason: str) -> None:
        """Zero the force at once and keep it zero (a halt, the end of a session)."""
        ...


@runtime_checkable
class Strategy(Protocol):
    """A command strategy (thesis §6): master state -> joint command of the next cycle.

    Optional, for force feedback (issue 19): ``master_jacobian(master, slave, out) -> bool``
    fills ``out`` (nv, n_master joints) with how the command answers the master's joints,
    ∂q/∂θ, at this reading (a rate axis: how its speed answers, times a look-ahead time);
    False (or no such method) declines, and the operator feels no force through it.

    Optional, for the run log: ``log_fields`` (a tuple of names) and ``log_values(out)``,
    which fills ``out`` (one float per name) with what the last command did; each becomes
    a ``strategy_<name>`` column of ``cycles.csv`` (the Cartesian strategy's dropped yaw,
    its singularity measure and slow-down)."""

    #: the name it is registered under (entry point group ``modelctl.strategies``)
    name: str

    def engage(self, master: MasterState, slave: SlaveState) -> None:
        """The deadman was pressed: capture the master-slave offset (clutch)."""
        ...

    def command(self, master: MasterState, slave: SlaveState, dt: float) -> np.ndarray:
        """The joint command for the next cycle (model joint values). The array may be
        reused by the next call."""
        ...


class ArmState(Protocol):
    """A reading of the arm: ``t`` (s, the clock of the arm's driver), ``q`` (model joint
    values) and ``ok`` (no joint reports a fault)."""

    @property
    def t(self) -> float: ...

    @property
    def q(self) -> np.ndarray: ...

    @property
    def ok(self) -> bool: ...


@runtime_checkable
class Arm(Protocol):
    """The slave arm. ``send`` and ``halt`` raise :class:`DeviceError` (after halting)."""

    def start(self) -> None: ...

    def read(self) -> ArmState: ...

    def send(self, q: np.ndarray, dt: float) -> ArmState: ...

    def cut(self) -> None:
        """Start closing the tool and reopening it; returns at once."""
        ...

    @property
    def cutting(self) -> bool: ...

    def halt(self, reason: str) -> None: ...

    def close(self) -> None: ...


@runtime_checkable
class Clock(Protocol):
    """The loop's clock. ``now()`` in s; ``sleep_until(t)`` returns at ``t`` or later."""

    def now(self) -> float: ...

    def sleep(self, seconds: float) -> None: ...

    def sleep_until(self, t: float) -> None: ...

    def lateness(self, t: float) -> float:
        """How far past ``t`` the clock is now, s (negative: early)."""
        ...
