"""Fixtures: the simulated arm on a fresh python-can virtual channel, and a driver on it."""

from __future__ import annotations

import itertools
from collections.abc import Iterator

import pytest

from hardware.powercube.driver import DriverOptions, PowerCube
from hardware.powercube.sim import SimulatedArm, thesis_arm_specs

#: Generous reply timeout: the in-process virtual bus sees thread stalls of tens of ms on a
#: loaded 2-core machine (the hardware default is 30 ms).
TEST_OPTIONS = DriverOptions(timeout=0.25, halt_wait=0.0, reset_wait=0.0)
IDS = (1, 2, 3, 4, 5, 6)
_count = itertools.count()


@pytest.fixture
def options() -> DriverOptions:
    return TEST_OPTIONS


@pytest.fixture
def channel() -> str:
    return f"pytest-powercube-{next(_count)}"


@pytest.fixture
def sim(channel: str) -> Iterator[SimulatedArm]:
    arm = SimulatedArm({"interface": "virtual", "channel": channel}, thesis_arm_specs()).start()
    yield arm
    arm.stop()


@pytest.fixture
def cube(sim: SimulatedArm, channel: str) -> Iterator[PowerCube]:
    drv = PowerCube.open(f"VIRTUAL:{channel},1000", IDS, options=TEST_OPTIONS)
    yield drv
    drv.close()
