"""The sphere model: which pairs, what margins, single and batch evaluation agree."""

from __future__ import annotations

import dataclasses
import itertools
import math

import numpy as np
import pytest

from modelctl.errors import ConfigError
from modelctl.kinematics.chain import Chain
from modelctl.safety.spheres import SphereModel


def test_every_pair_of_non_neighbouring_links_is_checked(spheres):
    links = ["base_link", "link1", "link2", "link3", "link4", "link5"]
    expected = {(a, b) for a, b in itertools.combinations(links, 2)
                if abs(links.index(a) - links.index(b)) >= 2}
    assert set(spheres.body_pairs) == expected      # 10 pairs; the thesis checked 2 of them
    for i, j in zip(spheres.pair_i, spheres.pair_j, strict=True):
        a, b = links.index(spheres.links[i]), links.index(spheres.links[j])
        assert abs(a - b) >= 2


def test_sphere_count_follows_eq_8_1(spheres):
    """s_n = ceil((L - 2h) / 2h), h = sqrt((r - clearance)^2 - rho^2), s_n + 1 spheres."""
    def count(length, rho, r, clearance=0.002):
        h = math.sqrt((r - clearance) ** 2 - rho**2)
        span = length - 2 * h
        return 1 if span <= 0 else math.ceil(span / (2 * h)) + 1

    counts = {}
    for name in spheres.names:
        group = name.rsplit("[", 1)[0]
        counts[group] = counts.get(group, 0) + 1
    # the J1 module has an explicit flat-top cover (issue 10, part 4): two spheres
    assert counts["base_link/j1_module"] == 2
    assert counts["link1/j2_housing"] == count(0.163, 0.056, 0.060) == 6
    assert counts["link4/prl60"] == count(0.137, 0.040, 0.050) == 3
    assert counts["link5/cutter"] == count(0.112, math.hypot(0.015, 0.008), 0.024) == 5
    # the tool box: four quarter-box spheres instead of the thesis's one (issue 10, part 4:
    # fewer false alarms)
    assert counts["link5/gripper_body"] == 4
    assert counts["link5/fingers"] == count(0.082, math.hypot(0.03515, 0.015), 0.052) == 2
    assert counts["link3/link3_tube"] == count(0.080, 0.045, 0.050) == 3
    assert sum(counts.values()) == spheres.size


def test_margins_are_centre_distance_minus_radii_minus_buffer(arm, spheres):
    chain = Chain.from_model(arm)
    q = arm.sample(np.random.default_rng(2), 50)
    R, p = chain.forward(q)
    c = spheres.world_centres(R, p)
    m = spheres.pair_margins(c)
    for n in range(len(q)):
        for k, (i, j) in enumerate(zip(spheres.pair_i, spheres.pair_j, strict=True)):
            d = np.linalg.norm(c[n, i] - c[n, j])
            assert m[n, k] == pytest.approx(d - spheres.radii[i] - spheres.radii[j]
                                            - spheres.buffer, abs=1e-12)
    for dtype, tol in ((np.float64, 1e-12), (np.float32, 1e-6)):
        best, which = spheres.batch_min(chain, q, dtype)
        np.testing.assert_allclose(best, m.min(axis=1), atol=tol)
        if dtype is np.float64:   # pairs of symmetric spheres tie: compare their margins
            np.testing.assert_allclose(m[np.arange(len(q)), which], m.min(axis=1), atol=1e-12)


def test_single_and_batch_evaluation_agree(arm, guard):
    chain = Chain.from_model(arm)
    q = arm.sample(np.random.default_rng(4), 200)
    best, which = guard.spheres.batch_min(chain, q)
    for n in range(len(q)):
        s = guard.state.evaluate(q[n], q[n], 0.01)
        assert s.pair_margins.min() == pytest.approx(best[n], abs=1e-12)
        # symmetric spheres (e.g. along a housing's axis) tie: the chosen pair is a minimum
        assert s.pair_margins[which[n]] == pytest.approx(s.pair_margins.min(), abs=1e-12)


def test_codes_name_the_body_pair(spheres):
    k = int(np.flatnonzero([spheres.links[i] == "base_link" and spheres.links[j] == "link3"
                            for i, j in zip(spheres.pair_i, spheres.pair_j, strict=True)])[0])
    assert spheres.code(k) == "base_link-link3"
    assert spheres.describe(k).startswith("base_link/j1_module[")


def test_ignored_pairs_are_not_checked(arm, arm_config):
    sc = dataclasses.replace(arm_config.safety.self_collision,
                             ignore=(("base_link", "link2"),))
    model = SphereModel.from_settings(arm, sc)
    assert ("base_link", "link2") not in model.body_pairs
    assert len(model.body_pairs) == 9
    with pytest.raises(ConfigError, match="link 'link9'"):
        SphereModel.from_settings(arm, dataclasses.replace(sc, ignore=(("link9", "link2"),)))


def test_world_fixed_spheres_are_marked(spheres):
    assert [spheres.links[i] for i in np.flatnonzero(~spheres.moving)] == ["base_link"] * 2
