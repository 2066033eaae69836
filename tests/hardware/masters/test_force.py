"""The force a haptic master may render: clamp, no step, zero at once, passivity."""

from __future__ import annotations

import math

import numpy as np
import pytest
from hypothesis import given
from hypothesis import strategies as st

from hardware.masters.force import ForceLimits, ForceOutput

finite = st.floats(-50.0, 50.0, allow_nan=False)
vec = st.tuples(finite, finite, finite)


@given(st.lists(st.tuples(vec, vec, st.floats(1e-4, 0.02), st.booleans()), min_size=1,
                max_size=60),
       st.floats(0.1, 3.3), st.booleans(), st.floats(0.0, 5.0))
def test_the_norm_never_exceeds_the_clamp(steps, max_force, passivity, damping) -> None:
    fo = ForceOutput(ForceLimits(max_force=max_force, passivity=passivity, damping=damping,
                                 timeout=1.0))
    t = 0.0
    for force, velocity, dt, deadman in steps:
        t += dt
        fo.request(np.array(force), t)
        out = fo.tick(t, np.array(velocity), deadman)
        assert float(np.linalg.norm(out)) <= max_force + 1e-12


@given(st.lists(st.tuples(vec, st.floats(1e-4, 0.01)), min_size=2, max_size=80))
def test_the_force_never_steps(steps) -> None:
    lim = ForceLimits(max_force=3.0, max_rate=40.0, timeout=1.0, passivity=False)
    fo = ForceOutput(lim)
    t, prev = 0.0, np.zeros(3)
    for force, dt in steps:
        t += dt
        fo.request(np.array(force), t)
        out = fo.tick(t, np.zeros(3), True).copy()
        assert float(np.linalg.norm(out - prev)) <= lim.max_rate * dt + 1e-9
        prev = out


def _pushing(fo: ForceOutput, t: float) -> float:
    """Ask for 1.5 N every millisecond until it is rendered; the time of the last request."""
    for _ in range(200):                    # ramp up to the asked 1.5 N
        t += 0.001
        fo.request(np.array([1.5, 0.0, 0.0]), t)
        fo.tick(t, np.zeros(3), True)
    assert fo.tick(t, np.zeros(3), True)[0] == pytest.approx(1.5)
    return t


def test_zero_within_one_tick_of_a_stale_request_a_release_and_a_stop() -> None:
    fo = ForceOutput(ForceLimits(timeout=0.02))
    t = _pushing(fo, 0.0)
    # stale: the loop stops asking; ticks until 20 ms after the request still render, the
    # first tick after that renders nothing
    assert fo.tick(t + 0.0199, np.zeros(3), True)[0] > 0
    assert not fo.tick(t + 0.0201, np.zeros(3), True).any()
    assert "old" in fo.zero_reason
    t += 0.021
    # release: the deadman lets go
    t = _pushing(fo, t)
    assert not fo.tick(t + 0.001, np.zeros(3), False).any()
    # a halt or an error: latched until resume, whatever the loop asks
    t = _pushing(fo, t + 0.002)
    fo.stop("halt")
    fo.request(np.array([1.0, 0.0, 0.0]), t)    # the request of a stopped loop is ignored
    assert not fo.tick(t + 0.001, np.zeros(3), True).any()
    assert fo.zero_reason == "stopped: halt"


def test_a_bad_request_stops_the_force() -> None:
    fo = ForceOutput()
    t = _pushing(fo, 0.0)
    fo.request(np.array([math.nan, 0.0, 0.0]), t)
    assert not fo.tick(t + 0.001, np.zeros(3), True).any()
    assert fo.stopped is not None


def test_the_device_maximum_bounds_the_configured_one() -> None:
    with pytest.raises(ValueError, match="nominal maximum"):
        ForceLimits(max_force=4.0)


def _wall(passivity: bool, seconds: float = 3.0) -> tuple[float, float, float, float]:
    """A stiff virtual wall (800 N/m at x > 0) computed by a 100 Hz loop from the sampled
    stylus position (zero-order hold), rendered at 1 kHz into a hand that holds the stylus
    (a spring of 150 N/m toward 4 mm inside the wall, 0.3 N·s/m, 40 g): the delay makes the
    wall active. Returns the tail's peak-to-peak motion, the deepest penetration, and the
    smallest energy the observer saw."""
    fo = ForceOutput(ForceLimits(max_force=3.3, timeout=0.05,
                                 passivity=passivity))
    dt, x, v, xs, lowest = 0.001, 0.0, 0.0, [], 0.0
    last = -1.0
    for k in range(int(seconds / dt)):
        t = k * dt
        if t - last >= 0.01 - 1e-9:
            last = t
            fo.request(np.array([-800.0 * max(x, 0.0), 0.0, 0.0]), t)
        f = fo.tick(t, np.array([v, 0.0, 0.0]), True)[0]
        v += (f + 150.0 * (0.004 - x) - 0.3 * v) / 0.04 * dt
        x += v * dt
        xs.append(x)
        lowest = min(lowest, fo.energy)
    tail = np.array(xs[int(0.75 * len(xs)):])
    return float(tail.max() - tail.min()), float(max(xs)), lowest, fo.energy


def test_passivity_keeps_a_stiff_delayed_wall_from_oscillating() -> None:
    active_pp, active_depth, _, generated = _wall(False)
    passive_pp, passive_depth, lowest, last = _wall(True)
    assert active_pp > 0.03             # without it: the hand bounces off the wall
    assert generated < -1.0             # ... on joules of energy the delayed wall generated
    assert passive_pp < 0.1 * active_pp  # with it: a small, bounded motion
    assert passive_depth < 0.005 < active_depth
    # what the rate limit holds back of the controller's damping is a small deficit: the
    # device never owes more than a few millijoules (against joules without it)
    assert lowest > -0.01 and last > -0.01
