"""Which link pairs ``spheres fit`` checks on their convex pieces instead of their spheres.

Spheres cost the guard little per pair but reject configurations where the geometry is
apart: every point of a link lies ``clearance`` inside its spheres, and two spheres meet
``buffer`` before they touch, so two links closer than about 2 clearances + buffer (9 mm by
default) plus the spheres' bulge are always refused. The exact pairs
(:mod:`.rules.exact_pairs`) refuse only what is closer than their safety distance on the
convex pieces, but cost a GJK run per close piece pair per check.

On the fitting samples, with the truth of every judged pair known (coal, :mod:`.acm`):

- ``over[n, k]``: the spheres of pair k overlap at sample n;
- ``exact[n, k]``: pair k's pieces are closer than the safety distance;
- ``cost[k]``: the piece pairs of k that ran GJK, per check, on average.

First, every pair whose spheres overlap in at least ``UNRESOLVABLE`` of the samples where
the pair itself is apart is moved, whatever it costs: the spheres cannot tell it apart, and
left to them it would refuse most of the workspace. Then, greedily, the pair whose move
from the spheres to the pieces gains most per unit of cost (``cost + COST_FLOOR``) is
moved, while the false-alarm rate is above ``target``, the gain is at least ``min_gain``
and the exact pairs' cost stays within ``budget`` GJK iterations per check. The gain
counts the false alarms the move removes and, weighted by ``MULTIPLICITY``, the false
rejections by single pairs it removes: where several pairs' spheres refuse the same
samples, no one move lowers the rate, but each removes its share.
A move never misses a collision: the pieces contain the geometry.
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np

#: a pair whose spheres overlap in this fraction of the samples where it is apart is exact
UNRESOLVABLE = 0.5
#: added to each pair's cost, so that a pair with no GJK runs still counts as a pair
COST_FLOOR = 0.25
#: a move must lower the false alarms by at least this fraction of the samples
MIN_GAIN = 5e-4
#: GJK iterations per check the exact pairs may cost, on average over the samples (about
#: 0.1-0.2 µs each on this machine, docs/performance.md)
BUDGET = 40.0
#: weight of a false rejection by one pair (a sample refused falsely by m pairs counts m)
MULTIPLICITY = 0.2


@dataclass(frozen=True)
class Choice:
    """The exact pairs chosen (column indices), and the rates on the samples."""

    columns: tuple[int, ...]
    false_alarm_rate: float
    #: the rate before any move (spheres only)
    spheres_only: float
    #: GJK iterations per check of the chosen pairs (on average)
    cost: float


def choose(over: np.ndarray, exact: np.ndarray, cost: Sequence[float], hit: np.ndarray,
           target: float, budget: float = BUDGET, min_gain: float = MIN_GAIN,
           start: Sequence[int] = (), apart: np.ndarray | None = None) -> Choice:
    """The choice of the module docstring; ``start``: columns already exact; ``apart``
    (N, K): each pair's own geometry is apart (for the unresolvable pairs)."""
    n, k = over.shape
    chosen = list(start)
    if apart is not None:
        for c in range(k):
            own = np.count_nonzero(over[:, c] & apart[:, c]) / max(1, np.count_nonzero(
                apart[:, c]))
            if c not in chosen and np.isfinite(cost[c]) and own >= UNRESOLVABLE:
                chosen.append(c)
    is_exact = np.zeros(k, dtype=bool)
    is_exact[chosen] = True
    # how many sources reject each sample: sphere pairs not exact, exact pairs
    count = over[:, ~is_exact].sum(axis=1) + exact[:, is_exact].sum(axis=1)
    free = ~hit

    def rate(c: np.ndarray) -> float:
        return float(np.count_nonzero((c > 0) & free)) / n

    def false_rejections(c: np.ndarray) -> float:
        return float(c[free].sum()) / n

    first = float(np.count_nonzero(over.any(axis=1) & free)) / n
    now = rate(count)
    spent = float(sum(cost[c] for c in chosen))
    while now > target:
        best, best_score, best_rate = -1, 0.0, now
        for c in range(k):
            if is_exact[c] or spent + cost[c] > budget:
                continue
            moved = count - over[:, c] + exact[:, c]
            r = rate(moved)
            gain = now - r + MULTIPLICITY * (false_rejections(count) - false_rejections(moved))
            score = gain / (cost[c] + COST_FLOOR)
            if gain >= min_gain and score > best_score:
                best, best_score, best_rate = c, score, r
        if best < 0:
            break
        count = count - over[:, best] + exact[:, best]
        is_exact[best] = True
        chosen.append(best)
        spent += cost[best]
        now = best_rate
    return Choice(tuple(chosen), now, first, spent)
