"""A tiny simulated study run once, uninterrupted: what every resumed run must reproduce.

2 participants × 2 strategies, 1 s of simulated time per trial (all capped): four real
trials on the simulated arm (about 0.3 s of wall time each here).
"""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path
from typing import Any

import pytest

from modelctl.experiment.grid import GridPoint, parse_grid
from modelctl.experiment.identity import study_identity
from modelctl.experiment.runner import run_trials
from modelctl.experiment.simulate import TrialResult, TrialSpec, plan_study
from modelctl.experiment.simulated import collect, write_outputs

PARTICIPANTS = 2
STRATEGIES = ("ppc", "bpsc")
SEED = 7
CAP = 1.0


@dataclass(frozen=True)
class Study:
    """The plan, its identity and the results of the uninterrupted run (the fixture
    ``study``; test modules cannot import this file under ``--import-mode=importlib``)."""

    #: the same study on the command line
    cli_args = ("experiment", "--participants", str(PARTICIPANTS), "--strategies",
                ",".join(STRATEGIES), "--seed", str(SEED), "--duration", f"{CAP:g}")
    seed = SEED

    points: list[GridPoint]
    specs: list[TrialSpec]
    identity: dict[str, Any]
    results: list[TrialResult]           # sorted by (point, participant, order)
    study_file: bytes                    # the study file of the uninterrupted run

    def write(self, results: list[TrialResult], out: Path) -> bytes:
        write_outputs(collect(results, self.points, [out]), None, STRATEGIES)
        return out.read_bytes()


def plan() -> tuple[list[GridPoint], list[TrialSpec], dict[str, Any]]:
    points = parse_grid([], STRATEGIES)
    specs = plan_study(PARTICIPANTS, STRATEGIES, SEED, points, CAP)
    identity = study_identity(specs, participants=PARTICIPANTS, strategies=STRATEGIES,
                              seed=SEED, points=points, duration=CAP)
    return points, specs, identity


@pytest.fixture(scope="session")
def study(tmp_path_factory: pytest.TempPathFactory) -> Study:
    points, specs, identity = plan()
    results = run_trials(specs)
    out = tmp_path_factory.mktemp("uninterrupted") / "study.csv"
    write_outputs(collect(results, points, [out]), None, STRATEGIES)
    return Study(points, specs, identity, results, out.read_bytes())
