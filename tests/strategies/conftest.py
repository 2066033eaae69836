"""Helpers for the strategy tests: master and slave states built by hand."""

from __future__ import annotations

import numpy as np
import pytest

from modelctl.seams import DEADMAN, MasterState, SlaveState


def master(joints, t: float = 0.0, buttons: int = DEADMAN) -> MasterState:
    j = np.zeros(6)
    j[:len(joints)] = joints
    return MasterState(t, j, buttons)


def slave(arm, q, clearance: float = float("inf")) -> SlaveState:
    q = np.array(q, dtype=float)
    return SlaveState(0.0, q.copy(), q.copy(), clearance, np.array(arm.lower) + 0.01,
                      np.array(arm.upper) - 0.01)


@pytest.fixture(scope="session")
def make_master():
    return master


@pytest.fixture(scope="session")
def make_slave():
    return slave
