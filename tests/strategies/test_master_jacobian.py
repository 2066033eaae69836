"""The strategies' master Jacobians (force feedback) against finite differences of their
own commands."""

from __future__ import annotations

import numpy as np
import pytest

from hardware.masters.omni_ranges import HOME
from modelctl.seams import DEADMAN, MasterState, SlaveState
from strategies.registry import create


@pytest.mark.parametrize("name", ["ppc", "bpsc", "hybrid"])
def test_the_position_axes_match_finite_differences(arm, name) -> None:
    strategy = create(name, arm, {}, "test")
    q = np.array([0.1, -0.6, 0.2, 1.5, 0.0])
    lower, upper = np.full(5, -10.0), np.full(5, 10.0)      # no clamp in the way
    slave = SlaveState(0.0, q.copy(), q.copy(), np.inf, lower, upper)
    theta = np.array(HOME, dtype=float) + np.array([0.1, 0.1, 0.05, 0.2, 0.0, 0.0])
    ms = MasterState(0.0, theta.copy(), DEADMAN)
    strategy.engage(ms, slave)
    A = np.zeros((5, 6))
    assert strategy.master_jacobian(ms, slave, A)
    base = strategy.command(MasterState(0.0, theta.copy(), DEADMAN), slave, 0.01).copy()
    rate_axis = name in ("bpsc",)
    for j in range(6):
        h = 1e-6
        t2 = theta.copy()
        t2[j] += h
        strategy.engage(ms, slave)                 # the same clutch for both evaluations
        q_h = strategy.command(MasterState(0.0, t2, DEADMAN), slave, 0.01)
        fd = (q_h - base) / h
        rows = slice(1, 5) if rate_axis else slice(0, 5)
        np.testing.assert_allclose(A[rows, j], fd[rows], atol=1e-5)


def test_the_rate_axis_is_its_mean_slope_times_the_look_ahead(arm) -> None:
    from strategies.bpsc import LOOK_AHEAD

    s = create("bpsc", arm, {}, "test")
    q = np.zeros(5)
    slave = SlaveState(0.0, q.copy(), q.copy(), np.inf, np.full(5, -3.0), np.full(5, 3.0))
    ms = MasterState(0.0, np.array(HOME, dtype=float), DEADMAN)
    s.engage(ms, slave)
    A = np.zeros((5, 6))
    assert s.master_jacobian(ms, slave, A)
    f = s.base.speed
    assert A[0, 0] == pytest.approx(f.max_speed / f.max_displacement * LOOK_AHEAD)
