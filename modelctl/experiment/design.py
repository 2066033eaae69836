"""The design of a simulated study: participants, their order of strategies, their seeds.

- **Order** (counterbalancing): participant k (0-based) runs the strategies in the order of
  row k mod m of the cyclic Latin square of the m strategies (row r = the strategies
  rotated by r). With two strategies, half the participants start with each (every one
  when the number of participants is even); with three, each strategy is first, second
  and third equally often over every three participants. The thesis ran every participant
  PPC first (order and strategy confounded, docs/experiment.md); this design does not.
- **Seeds**, from numpy's ``SeedSequence`` (entropy = the study seed) with a spawn key, so
  each stream depends only on what it names, never on how many trials ran before it, in
  which process, or in which order:

  - the participant's skill: ``spawn_key = (1, k)``, a generator drawing
    ``OperatorSkill().varied(rng, spread)``: the same person in every trial and at every
    grid point;
  - the trial's operator seed: ``spawn_key = (2, k, crc32(strategy name))``, a 32-bit
    integer given to the scripted operator (its noise, aim and tremor).

Participants are named ``P01``, ``P02`` … (zero-padded, so names sort as numbers).
"""

from __future__ import annotations

import zlib
from dataclasses import replace
from typing import Any

import numpy as np

from modelctl.operator.skill import OperatorSkill

#: relative spread of the per-participant variation (log-normal, see OperatorSkill.varied)
DEFAULT_SPREAD = 0.2


def participant_names(n: int) -> list[str]:
    width = max(2, len(str(n)))
    return [f"P{k + 1:0{width}d}" for k in range(n)]


def strategy_order(k: int, strategies: tuple[str, ...]) -> tuple[str, ...]:
    """Row k mod m of the cyclic Latin square of the m strategies."""
    m = len(strategies)
    r = k % m
    return strategies[r:] + strategies[:r]


def _sequence(study_seed: int, *key: int) -> np.random.SeedSequence:
    return np.random.SeedSequence(entropy=int(study_seed), spawn_key=tuple(int(x) for x in key))


def strategy_key(strategy: str) -> int:
    """A stable number for a strategy name (CRC-32 of its UTF-8 bytes)."""
    return zlib.crc32(strategy.encode("utf-8"))


def trial_seed(study_seed: int, k: int, strategy: str) -> int:
    """The scripted operator's seed of participant k's trial of ``strategy``."""
    return int(_sequence(study_seed, 2, k, strategy_key(strategy))
               .generate_state(1, dtype=np.uint32)[0])


def participant_skill(study_seed: int, k: int, spread: float = DEFAULT_SPREAD,
                      base: OperatorSkill | None = None,
                      changes: dict[str, Any] | None = None) -> OperatorSkill:
    """Participant k's operator: the base skill (with ``changes``), varied by ``spread``."""
    skill = base or OperatorSkill()
    if changes:
        skill = replace(skill, **changes)
    if spread == 0:
        return skill
    rng = np.random.default_rng(_sequence(study_seed, 1, k))
    return skill.varied(rng, spread)
