"""§8.2's printed collision condition misses collisions (docs/thesis-errata.md, E6)."""

from __future__ import annotations

import numpy as np

from modelctl.kinematics.chain import Chain


def test_8_2_printed_condition_misses_overlapping_spheres(arm, spheres):
    """Printed: collision when |c_i - c_j| < |r_i - r_j|. Two spheres overlap when the
    distance is below r_i + r_j; with the printed test, equal radii never collide at all."""
    chain = Chain.from_model(arm)
    q = arm.sample(np.random.default_rng(2012), 20000)
    c = spheres.world_centres(*chain.forward(q))
    d = np.linalg.norm(c[:, spheres.pair_i] - c[:, spheres.pair_j], axis=2)
    ri, rj = spheres.radii[spheres.pair_i], spheres.radii[spheres.pair_j]
    overlapping = np.any(d < ri + rj, axis=1)
    printed = np.any(d < np.abs(ri - rj), axis=1)
    missed = overlapping & ~printed
    print(f"\n(8.2) of {len(q)} configurations, {overlapping.sum()} have overlapping spheres; "
          f"the printed condition flags {printed.sum()}, missing {missed.sum()}")
    assert overlapping.sum() > 100
    assert missed.sum() == overlapping.sum() - printed.sum() > 0.5 * overlapping.sum()
