"""Which pairs go to the convex pieces (modelctl.safety.exact_choice), on synthetic
verdicts: the rate it reports recounted here, the budget kept, the useless moves left out,
the pairs the spheres cannot tell apart always moved."""

from __future__ import annotations

import numpy as np
from hypothesis import given, settings
from hypothesis import strategies as st

from modelctl.safety.exact_choice import UNRESOLVABLE, choose


def _verdicts(seed: int, n: int = 400, k: int = 6):
    rng = np.random.default_rng(seed)
    hit = rng.random(n) < 0.1
    over = rng.random((n, k)) < rng.uniform(0.0, 0.2, k)
    over[hit] |= rng.random((int(hit.sum()), k)) < 0.5
    # the pieces reject a subset of what the spheres reject (they are tighter)
    exact = over & (rng.random((n, k)) < rng.uniform(0.0, 0.6, k))
    cost = rng.uniform(0.0, 5.0, k)
    return over, exact, cost, hit


def recount(over, exact, hit, columns) -> float:
    moved = np.zeros(over.shape[1], dtype=bool)
    moved[list(columns)] = True
    rejected = over[:, ~moved].any(axis=1) | exact[:, moved].any(axis=1)
    return float(np.count_nonzero(rejected & ~hit)) / len(hit)


@settings(max_examples=80)
@given(seed=st.integers(0, 2**31 - 1), target=st.floats(0.0, 0.2), budget=st.floats(0, 12))
def test_choice_is_within_budget_and_reports_its_rate(seed, target, budget):
    over, exact, cost, hit = _verdicts(seed)
    c = choose(over, exact, cost, hit, target, budget)
    assert len(set(c.columns)) == len(c.columns)
    assert c.cost == np.float64(sum(cost[k] for k in c.columns))
    assert c.cost <= budget + 1e-12
    assert c.false_alarm_rate == recount(over, exact, hit, c.columns)
    assert c.spheres_only == recount(over, exact, hit, ())
    if c.spheres_only <= target:
        assert c.columns == ()                 # nothing to gain: the spheres stay


def test_a_move_that_changes_nothing_is_not_made():
    over, exact, cost, hit = _verdicts(3)
    exact[:, 2] = over[:, 2]                   # the pieces refuse what the spheres refuse
    c = choose(over, exact, cost, hit, 0.0, 100.0)
    assert 2 not in c.columns and c.columns


def test_unresolvable_pairs_move_whatever_they_cost():
    over, exact, cost, hit = _verdicts(5)
    apart = np.ones_like(over)
    over[:, 4] = np.arange(len(hit)) % 2 == 0     # overlapping in half the samples
    exact[:, 4] = False
    cost[4] = 1e6
    assert np.count_nonzero(over[:, 4]) / len(hit) >= UNRESOLVABLE
    c = choose(over, exact, cost, hit, 0.5, 1.0, apart=apart)
    assert 4 in c.columns
    cost[4] = np.inf                            # an ignored pair: never moved
    assert 4 not in choose(over, exact, cost, hit, 0.5, 1.0, apart=apart).columns
