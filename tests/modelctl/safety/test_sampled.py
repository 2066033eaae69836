"""Per-pair verdicts on samples (modelctl.safety.sampled) against the sphere model's and
the exact rule's own numpy and per-call paths."""

from __future__ import annotations

import numpy as np

from modelctl.kinematics.chain import Chain
from modelctl.safety.rules import ExactPairs
from modelctl.safety.rules.exact_pairs import CUTOFF, TOLERANCE
from modelctl.safety.sampled import exact_margins, sphere_overlaps
from modelctl.safety.state import SafetyState


def test_sphere_overlaps_match_the_pair_margins(arm, spheres):
    Q = arm.sample(np.random.default_rng(2), 3000)
    got = sphere_overlaps(arm, spheres, Q)
    R, p = Chain.from_model(arm).forward(Q)
    margins = spheres.pair_margins(spheres.world_centres(R, p))
    want = np.stack([(margins[:, spheres.pair_code == c] < 0).any(axis=1)
                     for c in range(len(spheres.body_pairs))], axis=1)
    assert got.shape == want.shape and 0 < want.sum() < want.size
    np.testing.assert_array_equal(got, want)


def test_exact_margins_match_the_rule(arm):
    rule = ExactPairs(arm, (("base_link", "link3"), ("base_link", "link2")), 0.002)
    Q = arm.sample(np.random.default_rng(3), 300)
    margins, calls = exact_margins(rule, Q)
    state = SafetyState(arm, None)
    # beyond the cutoff a margin is a lower bound that depends on where GJK started (the
    # passes keep different warm starts); below it, the distance to GJK's tolerance
    cap = CUTOFF - TOLERANCE - 1e-6
    near = 0
    for n, q in enumerate(Q[:60]):
        rule.evaluate(q, state.evaluate(q, q, 0.01).placements)
        np.testing.assert_allclose(np.minimum(margins[n], cap), np.minimum(rule.margins, cap),
                                   atol=1e-6)
        assert np.all((margins[n] >= cap) == (rule.margins >= cap))
        near += int((margins[n] < cap).sum())
    assert near > 10
    np.testing.assert_allclose(np.minimum(margins.min(axis=1), cap),
                               np.minimum(rule.batch_margin(Q), cap), atol=1e-6)
    assert calls.shape == (rule.rows,) and (calls >= 0).all() and calls.sum() > 0
