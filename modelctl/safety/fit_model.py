"""The whole self-collision model of ``modelctl spheres fit``: spheres, exact pairs, pieces.

1. every collision element's candidate sphere covers (:mod:`.fitting`), and the convex
   pieces of every mesh (:mod:`.convex`);
2. ``samples`` configurations judged on the exact geometry with coal (:mod:`.acm`): the
   pairs in collision in every sample are ignored (no configuration separates them), every
   other pair not joined by a joint is judged;
3. every judged pair's verdict on its convex pieces, and its cost per check
   (:mod:`.sampled`);
4. the spheres refined where their false alarms come from (:mod:`.refine`), then the pairs
   the spheres serve worst moved to the exact pairs (:mod:`.exact_choice`), the spheres
   refined again without them, and the choice repeated once on the new spheres.

Nothing here writes a file: :mod:`.sphere_file` turns the result into the ``.toml`` section.
"""

from __future__ import annotations

import time
from dataclasses import dataclass, field

import numpy as np

from modelctl.model import RobotModel
from modelctl.safety.acm import PairEvidence, PairSamples, classify, sample_collisions
from modelctl.safety.convex import ElementPieces, fit_pieces
from modelctl.safety.exact_choice import BUDGET, choose
from modelctl.safety.fitting import Fitter
from modelctl.safety.refine import Judged, refine
from modelctl.safety.rules.exact_pairs import ExactPairs
from modelctl.safety.sampled import exact_margins, sphere_overlaps
from modelctl.safety.surfaces import surfaces


@dataclass(frozen=True)
class FitOptions:
    clearance: float = 0.002
    buffer: float = 0.005
    #: the exact pairs' safety distance (m)
    exact_buffer: float = 0.002
    max_spheres: int = 64
    samples: int = 10_000
    seed: int = 0
    #: false-alarm target of the refinement and of the exact-pair choice
    target: float = 0.03
    #: GJK iterations per check the exact pairs may cost
    budget: float = BUDGET


@dataclass(frozen=True)
class FitResult:
    judged: Judged
    evidence: tuple[PairEvidence, ...]
    samples: PairSamples
    #: the pairs checked on their convex pieces, and their pieces' cuts (joint frame)
    exact: tuple[tuple[str, str], ...]
    pieces: dict[str, ElementPieces]
    #: false alarms on the samples: spheres alone before the exact pairs; spheres and exact
    #: pairs together (the guard's, judged on every pair but the ignored ones)
    spheres_only_rate: float
    false_alarm_rate: float
    #: GJK iterations per check of the exact pairs, on average over the samples
    exact_cost: float
    #: per exact pair: collisions in the samples, GJK iterations per check
    exact_detail: dict[tuple[str, str], dict[str, float]] = field(default_factory=dict)
    times: dict[str, float] = field(default_factory=dict)


def _cuts(pieces: dict[str, ElementPieces]) -> dict[str, tuple[tuple[tuple[float, ...], ...],
                                                               float]]:
    return {name: (p.cuts, p.edge) for name, p in pieces.items() if p.cuts}


def fit_model(model: RobotModel, options: FitOptions) -> FitResult:
    """Fit the self-collision model (see the module docstring)."""
    times: dict[str, float] = {}
    t0 = time.perf_counter()
    fitter = Fitter(model, options.clearance)
    pieces = {s.name: fit_pieces(s) for s in surfaces(model) if s.kind == "mesh"}
    times["candidates"] = time.perf_counter() - t0

    t0 = time.perf_counter()
    samples = sample_collisions(model, options.samples, options.seed)
    evidence = list(classify(samples))
    ignore = tuple((e.a, e.b) for e in evidence if e.kind == "always")
    columns = [k for k, p in enumerate(samples.pairs) if p not in set(ignore)]
    hit = (samples.hits[:, columns].any(axis=1) if columns
           else np.zeros(len(samples.q), dtype=bool))
    times["samples"] = time.perf_counter() - t0

    # every judged pair on its convex pieces: its rejections and cost per check
    t0 = time.perf_counter()
    k = len(samples.pairs)
    exact_rej = np.zeros((len(samples.q), k), dtype=bool)
    cost = np.zeros(k)
    if columns:
        rule = ExactPairs(model, [samples.pairs[c] for c in columns], options.exact_buffer,
                          cuts=_cuts(pieces))
        margins, calls = exact_margins(rule, samples.q)
        index = {p: c for c, p in enumerate(samples.pairs)}
        for e, pair in enumerate(rule.element_body_pairs):
            c = index[pair]
            exact_rej[:, c] |= margins[:, e] < 0.0
            cost[c] += calls[e]
    for c in range(k):
        if c not in columns:
            cost[c] = np.inf                    # ignored pairs are never exact
    times["pieces_judged"] = time.perf_counter() - t0

    t0 = time.perf_counter()
    # the spheres as first chosen; the pairs they serve worst go to the pieces, then the
    # spheres are refined without them, and the choice is made once more on those spheres
    judged = refine(model, fitter, samples, options.max_spheres, options.buffer, ignore,
                    options.target, max_rounds=0, hit=hit)
    spheres_only = judged.false_alarm_rate
    chosen: tuple[int, ...] = ()
    previous: tuple[int, ...] | None = None
    for _ in range(2):
        if options.budget > 0:
            over = _overlaps_by_column(model, judged, samples)
            chosen = choose(over, exact_rej, cost, hit, options.target, options.budget,
                            start=chosen, apart=~samples.hits).columns
        if chosen == previous:
            break
        previous = chosen
        exact = tuple(samples.pairs[c] for c in chosen)
        rejected = (exact_rej[:, list(chosen)].any(axis=1) if chosen
                    else np.zeros(len(samples.q), dtype=bool))
        judged = refine(model, fitter, samples, options.max_spheres, options.buffer, ignore,
                        options.target, exact=exact, hit=hit, exact_rejected=rejected)
    times["refine"] = time.perf_counter() - t0
    exact = tuple(samples.pairs[c] for c in chosen)
    rejected = (exact_rej[:, list(chosen)].any(axis=1) if chosen
                else np.zeros(len(samples.q), dtype=bool))
    over = _overlaps_by_column(model, judged, samples)
    final = float(np.count_nonzero((over.any(axis=1) | rejected) & ~hit)) / len(samples.q)
    for n, e in enumerate(evidence):
        if (e.a, e.b) in exact:
            evidence[n] = PairEvidence(e.a, e.b, "exact", e.collisions, e.samples)
    objs = model.geometry.geometryObjects
    used = (set() if not exact else
            {objs[i].name for i in ExactPairs(model, exact, options.exact_buffer,
                                              cuts=_cuts(pieces)).elements})
    detail = {samples.pairs[c]: {"collisions": int(samples.hits[:, c].sum()),
                                 "gjk_iterations_per_check": float(cost[c])} for c in chosen}
    return FitResult(judged, tuple(evidence), samples, exact,
                     {n: p for n, p in pieces.items() if n in used}, spheres_only, final,
                     float(sum(cost[c] for c in chosen)), detail, times)


def _overlaps_by_column(model: RobotModel, judged: Judged, samples: PairSamples
                        ) -> np.ndarray:
    """(N, K): the spheres of each sampled pair overlap (False where not checked)."""
    over = sphere_overlaps(model, judged.spheres, samples.q)
    out = np.zeros((len(samples.q), len(samples.pairs)), dtype=bool)
    index = {p: c for c, p in enumerate(samples.pairs)}
    for code, pair in enumerate(judged.spheres.body_pairs):
        if pair in index:
            out[:, index[pair]] = over[:, code]
    return out
