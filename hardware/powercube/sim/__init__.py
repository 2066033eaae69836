"""Simulated PowerCube arm speaking the real wire protocol on a python-can bus.

:class:`SimulatedArm` is a separate node with its own ``can.Bus`` and thread; the driver
talks to it exactly as to hardware. :func:`start_simulated_arm` is the embedded default of
the main job: the simulator on a fresh python-can virtual channel plus a started
:class:`~hardware.powercube.arm.PowerCubeArm` connected to it::

    with start_simulated_arm() as session:
        state = session.arm.send(q, dt)
"""

from __future__ import annotations

import dataclasses
import itertools
import os
import time
from collections.abc import Callable, Sequence

from ..arm import ArmConfig, PowerCubeArm
from ..driver import DriverOptions
from .module import ModuleSpec, SimModule, thesis_arm_specs
from .node import ModuleSnapshot, SimulatedArm

__all__ = [
    "ModuleSnapshot",
    "ModuleSpec",
    "SimModule",
    "SimulatedArm",
    "SimulatedArmSession",
    "start_simulated_arm",
    "thesis_arm_specs",
]

_counter = itertools.count()


class SimulatedArmSession:
    """A running simulator and the arm connected to it; closable, a context manager."""

    def __init__(self, sim: SimulatedArm, arm: PowerCubeArm, channel: object) -> None:
        self.sim = sim
        self.arm = arm
        self.channel = channel

    def close(self) -> None:
        """Close the arm's bus, then stop the simulator."""
        try:
            self.arm.close()
        finally:
            self.sim.stop()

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
    session = SimulatedArmSession(sim, arm, channel)
    if start:
        try:
            arm.start()
        except BaseException:
            sim.stop()
            raise
    return session
