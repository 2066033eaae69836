"""The design of a simulated study: counterbalanced orders and seeds (pure functions)."""

from __future__ import annotations

from collections import Counter

import numpy as np
import pytest
from hypothesis import given
from hypothesis import strategies as st

from modelctl.experiment.design import (
    participant_names,
    participant_skill,
    strategy_order,
    trial_seed,
)
from modelctl.operator.skill import OperatorSkill


def test_two_strategies_half_the_participants_start_with_each():
    orders = [strategy_order(k, ("ppc", "bpsc")) for k in range(10)]
    assert Counter(o[0] for o in orders) == {"ppc": 5, "bpsc": 5}
    assert all(sorted(o) == ["bpsc", "ppc"] for o in orders)


@given(st.integers(1, 5), st.integers(1, 4))
def test_every_block_of_m_participants_is_a_latin_square(m, blocks):
    strategies = tuple(f"s{i}" for i in range(m))
    rows = [strategy_order(k, strategies) for k in range(m * blocks)]
    for position in range(m):                # each strategy equally often in each position
        counts = Counter(r[position] for r in rows)
        assert counts == {s: blocks for s in strategies}
    assert all(sorted(r) == sorted(strategies) for r in rows)


def test_names_sort_as_numbers():
    names = participant_names(12)
    assert names[0] == "P01" and names[-1] == "P12" and sorted(names) == names


def test_trial_seeds_depend_on_what_they_name_only():
    seeds = {(k, s): trial_seed(7, k, s) for k in range(20) for s in ("ppc", "bpsc")}
    assert len(set(seeds.values())) == len(seeds)             # all distinct
    assert trial_seed(7, 3, "bpsc") == seeds[(3, "bpsc")]     # no hidden state
    assert trial_seed(8, 3, "bpsc") != seeds[(3, "bpsc")]
    # computed independently: SeedSequence with the documented spawn key
    import zlib

    ss = np.random.SeedSequence(7, spawn_key=(2, 3, zlib.crc32(b"bpsc")))
    assert seeds[(3, "bpsc")] == int(ss.generate_state(1, dtype=np.uint32)[0])


def test_a_participant_is_the_same_person_in_every_trial_and_people_differ():
    a = participant_skill(1, 0)
    assert a == participant_skill(1, 0)
    b = participant_skill(1, 1)
    assert a != b and a.reaction_time != b.reaction_time
    assert participant_skill(1, 0, spread=0.0) == OperatorSkill()
    slow = participant_skill(1, 0, changes={"reaction_time": 0.4})
    assert slow.reaction_time == pytest.approx(a.reaction_time * 2)
