"""The timed ring and its follower against a brute-force lookup: the newest sample taken
at or before the time asked, None when the ring keeps none that old."""

from __future__ import annotations

import numpy as np
import pytest

from modelctl.operator.history import Follower, TimedRing


def brute(times: list[float], capacity: int, t: float) -> int | None:
    """Sample number (in push order) of the newest kept sample at or before ``t``."""
    kept = range(max(0, len(times) - capacity), len(times))
    found = [k for k in kept if times[k] <= t]
    return found[-1] if found else None


def filled(times: list[float], capacity: int) -> TimedRing:
    ring = TimedRing(capacity, 2)
    for k, t in enumerate(times):
        ring.push(t, (float(k), t))
    return ring


def sample(ring: TimedRing, row) -> int | None:
    return None if row is None else int(row[0])


@pytest.mark.parametrize("capacity", [7, 64, 1000])
def test_lookups_find_the_newest_sample_not_after_the_time(capacity):
    rng = np.random.default_rng(capacity)
    # the loop's period with jitter, repeated times and a pause
    steps = rng.choice([0.0, 0.01, 0.01, 0.01, 0.013, 0.5], size=300)
    times = np.cumsum(steps).tolist()
    ring = filled(times, capacity)
    assert ring.ordered
    for t in rng.uniform(-0.1, times[-1] + 0.1, size=400).tolist() + times:
        assert sample(ring, ring.at(t)) == brute(times, capacity, t)


@pytest.mark.parametrize("capacity", [7, 64, 1000])
def test_a_follower_answers_as_the_ring_does(capacity):
    rng = np.random.default_rng(7 + capacity)
    ring = TimedRing(capacity, 2)
    delayed, rare = Follower(ring), Follower(ring)
    times: list[float] = []
    t = 0.0
    for k in range(600):
        t += float(rng.choice([0.0, 0.01, 0.01, 0.012, 0.3]))
        times.append(t)
        ring.push(t, (float(k), t))
        # asked every sample (the operator's look) and now and then (the seen speed)
        q = t - 0.2
        assert sample(ring, delayed.at(q)) == brute(times, capacity, q)
        if rng.uniform() < 0.05:
            q = t - 0.3
            assert sample(ring, rare.at(q)) == brute(times, capacity, q)
    # an earlier time than the last one asked: still the right answer
    assert sample(ring, delayed.at(t - 1.0)) == brute(times, capacity, t - 1.0)


def test_a_ring_whose_times_went_back_is_looked_up_by_the_ring_itself():
    ring = TimedRing(16, 2)
    follower = Follower(ring)
    for k, t in enumerate([0.0, 0.01, 0.02, 0.015, 0.03]):
        ring.push(t, (float(k), t))
    assert not ring.ordered
    assert follower.at(0.025) is ring.at(0.025)


def test_a_row_of_the_wrong_width_is_refused():
    with pytest.raises(ValueError, match="3 values"):
        TimedRing(4, 3).push(0.0, (1.0, 2.0))
