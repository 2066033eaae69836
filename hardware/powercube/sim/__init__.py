"""Simulated PowerCube arm speaking the real wire protocol on a python-can bus.

The modules are one bus node, :class:`SimNode` (frames in, replies out, the time given on
every call), served by one of three front ends; the driver talks to each exactly as to
hardware:

- :func:`start_lockstep_arm`: a :class:`LockstepWire` on simulated time, in the caller's
  thread (the main job in simulated time, simulated studies: deterministic and fast);
- :func:`start_simulated_arm`: :class:`SimulatedArm`, its own ``can.Bus`` and thread, on a
  fresh python-can virtual channel or any interface (real time, one process);
- :mod:`hardware.powercube.sim.process`: the modules in their own process on the
  loopback wire of :mod:`hardware.loopcan` (a real-time session).

Each returns a :class:`SimulatedArmSession` with a started
:class:`~hardware.powercube.arm.PowerCubeArm`::

    with start_simulated_arm() as session:
        state = session.arm.send(q, dt)
"""

from __future__ import annotations

import dataclasses
import itertools
import os
import time
from collections.abc import Callable, Sequence

import can

from ..arm import ArmConfig, PowerCubeArm
from ..driver import DriverOptions
from .controls import NodeControls
from .lockstep import LockstepBus, LockstepWire, SimulationTime
from .module import ModuleSpec, SimModule, thesis_arm_specs
from .node import ModuleSnapshot, SimNode
from .threaded import SimulatedArm

__all__ = [
    "LockstepBus",
    "LockstepWire",
    "ModuleSnapshot",
    "ModuleSpec",
    "NodeControls",
    "SimModule",
    "SimNode",
    "SimulatedArm",
    "SimulatedArmSession",
    "start_lockstep_arm",
    "start_simulated_arm",
    "thesis_arm_specs",
]

_counter = itertools.count()


class SimulatedArmSession:
    """A running simulator and the arm connected to it; closable, a context manager.

    ``sim`` offers inspection and fault injection (:class:`NodeControls`); ``channel`` names
    the bus; :meth:`open_bus` gives another handle on it (the bus monitor's own)."""

    def __init__(self, sim: NodeControls, arm: PowerCubeArm, channel: object,
                 open_bus: Callable[[], can.BusABC], stop: Callable[[], None]) -> None:
        self.sim = sim
        self.arm = arm
        self.channel = channel
        self._open_bus = open_bus
        self._stop = stop

    def open_bus(self) -> can.BusABC:
        """A new bus handle on the simulated arm's bus, independent of the arm's."""
        return self._open_bus()

    def close(self) -> None:
        """Close the arm's bus, then stop the simulator."""
        try:
            self.arm.close()
        finally:
            self._stop()

    def __enter__(self) -> SimulatedArmSession:
        return self

    def __exit__(self, *exc: object) -> None:
        self.close()


class _ClockAdapter:
    """``now()``/``sleep(s)`` over a simulation clock: an object with both (e.g.
    ``modelctl.clock.SimClock``) is used as it is; a bare ``now`` function sleeps in real
    time."""

    def __init__(self, clock: Callable[[], float]) -> None:
        self.now = clock
        owner = getattr(clock, "__self__", None)
        self.sleep = getattr(owner, "sleep", None) or time.sleep


def start_simulated_arm(
    channel: str | None = None,
    *,
    interface: str = "virtual",
    config: ArmConfig | None = None,
    specs: Sequence[ModuleSpec] | None = None,
    clock: Callable[[], float] = time.monotonic,
    bitrate: int = 1_000_000,
    start: bool = True,
) -> SimulatedArmSession:
    """Start the simulated arm on ``interface``/``channel`` (default: a fresh virtual
    channel) in a background thread, and a :class:`PowerCubeArm` on its own bus instance
    connected to it (started unless ``start=False``). Module ids follow ``config``
    (default: joints 1–5, gripper 6, as in thesis Appendix 1)."""
    if config is None:
        # the in-process virtual bus sees thread stalls of tens of ms on loaded machines;
        # the simulated arm's default reply timeout allows for them (hardware: 30 ms)
        config = ArmConfig(options=DriverOptions(timeout=0.1))
    if channel is None:
        channel = f"modelctl-sim-{os.getpid()}-{next(_counter)}"
    bus_cfg = {"interface": interface, "channel": channel, "bitrate": bitrate}
    if specs is None:
        specs = thesis_arm_specs(tuple(config.joint_ids), config.gripper_id)
    sim = SimulatedArm(bus_cfg, specs, clock=clock).start()
    arm = PowerCubeArm(dataclasses.replace(config, init=bus_cfg),
                       clock=None if clock is time.monotonic else _ClockAdapter(clock))
    session = SimulatedArmSession(
        sim, arm, channel, lambda: can.Bus(interface=interface, channel=channel), sim.stop)
    return _started(session, start)


def start_lockstep_arm(
    clock: SimulationTime,
    *,
    config: ArmConfig | None = None,
    specs: Sequence[ModuleSpec] | None = None,
    start: bool = True,
) -> SimulatedArmSession:
    """The simulated arm on a :class:`LockstepWire` on the simulation clock ``clock``
    (``now()``, ``sleep(s)``, ``sleep_until(t)``, e.g. :class:`modelctl.clock.SimClock`),
    and a :class:`PowerCubeArm` on a handle of that wire whose motion waits and reply
    deadlines take the same clock (started unless ``start=False``)."""
    if config is None:
        config = ArmConfig()
    if specs is None:
        specs = thesis_arm_specs(tuple(config.joint_ids), config.gripper_id)
    wire = LockstepWire(clock, specs, channel=f"lockstep-{os.getpid()}-{next(_counter)}")
    bus = wire.open()
    arm = PowerCubeArm(dataclasses.replace(config, init={"interface": "lockstep",
                                                         "channel": wire.channel}),
                       bus=bus, clock=_ClockAdapter(clock.now))
    session = SimulatedArmSession(wire, arm, wire.channel, wire.open, wire.close)
    return _started(session, start)


def _started(session: SimulatedArmSession, start: bool) -> SimulatedArmSession:
    if start:
        try:
            session.arm.start()
        except BaseException:
            session.close()
            raise
    return session
