"""The sampled verification: the shipped spheres miss nothing, a shrunk model is caught."""

from __future__ import annotations

import shutil
from pathlib import Path

import numpy as np
import pytest

from modelctl.config import load_config
from modelctl.kinematics.chain import Chain
from modelctl.model import RobotModel
from modelctl.safety.spheres import SphereModel, body_names, neighbours
from modelctl.safety.verify import AGREE, ExactGeometry, crosscheck, verify

# the J1 module's flat-top cover (issue 10, part 4; was radius 0.065 by eq. 8.1)
J1_ENTRY = ('link = "base_link"\ncentres = [[0.0, 0.0, 0.014], [0.0, 0.0, 0.094]]\n'
            'radii = [0.0600, 0.0888]')
#: the covering's own centres for the J1 module, with radius 0.030 < the module's 0.056
J1_SHRUNK = ('link = "base_link"\ncentres = [[0.0, 0.0, 0.0289], [0.0, 0.0, 0.08], '
             '[0.0, 0.0, 0.1311]]\nradius = 0.030')


def sphere_model(urdf: Path) -> tuple[RobotModel, SphereModel]:
    model = RobotModel.from_urdf(urdf)
    cfg = load_config(urdf, required=True)
    return model, SphereModel.from_settings(model, cfg.safety.self_collision, cfg.path)


@pytest.fixture(scope="module")
def shipped(urdf_dir):
    return sphere_model(urdf_dir / "schunk_5dof.urdf")


@pytest.fixture(scope="module")
def shipped_result(shipped):
    model, spheres = shipped
    Q = model.sample(np.random.default_rng(11), 3000)
    return verify(model, spheres, Q, distance_samples=1500, crosscheck_samples=150)


@pytest.fixture(scope="module")
def shrunk(tmp_path_factory, urdf_dir):
    tmp = tmp_path_factory.mktemp("shrunk")
    text = (urdf_dir / "schunk_5dof.toml").read_text()
    assert J1_ENTRY in text, "the shipped toml changed; update the test's entry"
    shutil.copy(urdf_dir / "schunk_5dof.urdf", tmp / "arm.urdf")
    (tmp / "arm.toml").write_text(text.replace(J1_ENTRY, J1_SHRUNK))
    return sphere_model(tmp / "arm.urdf")


def test_exact_pairs_are_the_sphere_models_body_pairs(shipped):
    model, spheres = shipped
    exact = ExactGeometry(model, spheres)
    bodies = body_names(model)
    joint_of = {b: j for j, b in enumerate(bodies)}
    objs = model.geometry.geometryObjects
    per_body = {b: sum(1 for o in objs if bodies[o.parentJoint] == b) for b in bodies}
    assert exact.size == sum(per_body[a] * per_body[b] for a, b in spheres.body_pairs) == 41
    wanted = {frozenset(p) for p in spheres.body_pairs}
    for (a, b), code in zip(exact.pairs, exact.pair_codes, strict=True):
        ja, jb = objs[a].parentJoint, objs[b].parentJoint
        assert frozenset((bodies[ja], bodies[jb])) in wanted
        assert not neighbours(model, ja, jb)
        assert code == f"{bodies[ja]}-{bodies[jb]}"
    assert not any(neighbours(model, joint_of[a], joint_of[b]) for a, b in spheres.body_pairs)


def test_shipped_model_misses_nothing(shipped_result):
    v = shipped_result
    assert v.missed == 0 and v.worst is None and v.missed_by_pair == {}
    assert v.geometry_collisions > 0                   # the sample does reach collisions
    assert v.sphere_rejections >= v.geometry_collisions
    assert v.false_alarms == v.sphere_rejections - v.geometry_collisions
    assert 0.0 < v.false_alarm_rate < 0.5
    d = v.as_dict()
    assert d["missed_collisions"] == 0 and d["false_alarm_rate"] == v.false_alarm_rate


def test_sphere_distance_never_exceeds_geometry_distance(shipped_result):
    """Enclosed with 2 mm clearance on both links: geometry distance >= sphere distance + 4 mm."""
    c = shipped_result.conservativeness
    assert c.configurations == 1500 and c.apart > 0
    assert c.violations == 0
    assert c.gap["min"] >= 2 * 0.002 - AGREE
    assert c.gap["min"] <= c.gap["median"] <= c.gap["max"]


def test_coal_and_fcl_agree(shipped_result):
    x = shipped_result.crosscheck
    assert x.configurations == 150 and x.pair_checks == 150 * 41
    assert x.collision_disagreements == 0
    assert x.penetration_max_diff is not None and x.penetration_max_diff < AGREE
    assert x.separation_diff["median"] < 1e-6
    assert x.fcl_closer == 0                     # fcl never finds points closer than coal's
    assert x.coal_witnessed == x.fcl_farther     # where fcl says farther, coal has the points
    assert x.consistent


def test_crosscheck_sees_the_collisions(shipped):
    """Configurations picked in collision: both libraries report them pair by pair."""
    model, spheres = shipped
    exact = ExactGeometry(model, spheres)
    Q = model.sample(np.random.default_rng(3), 400)
    Q = Q[exact.collides(Q)][:40]
    assert Q.shape[0] == 40
    R, p = Chain.from_model(model).forward(Q)
    x = crosscheck(model, exact, Q, R, p)
    assert x.collision_disagreements == 0 and x.consistent
    assert x.penetration_max_diff is not None


def test_shrunk_model_misses_collisions(shrunk):
    model, spheres = shrunk
    Q = model.sample(np.random.default_rng(0), 1500)
    v = verify(model, spheres, Q, distance_samples=500, crosscheck_samples=20)
    assert v.missed > 0
    assert v.missed_by_pair and set(v.missed_by_pair) <= {"base_link-link2", "base_link-link3",
                                                          "base_link-link4", "base_link-link5"}
    w = v.worst
    assert w is not None and w.depth > 0.005 and "base_link/j1_module" in w.pair
    # the worst configuration is what it claims: spheres free, geometry penetrating
    q = np.array(w.q)[None, :]
    margin, _ = spheres.batch_min(Chain.from_model(model), q)
    assert margin[0] == pytest.approx(w.sphere_margin) and margin[0] >= 0.0
    exact = ExactGeometry(model, spheres)
    assert exact.collides(q)[0]
    assert exact.distances(q).min() == pytest.approx(-w.depth, abs=AGREE)   # EPA tolerance
    assert v.conservativeness.violations > 0


def test_collision_verdicts_match_signed_distances(shipped, shipped_result):
    """Pinocchio's default requests (no contacts) let coal call this pose free; ours do not.

    At q below, the link-2 tube is 37 mm deep in the J1 module; coal's boolean-only GJK
    path (Pinocchio's default GeometryData) reports no collision there.
    """
    model, spheres = shipped
    q = np.array([[0.7962769306209889, 1.5732697485285392, -1.6565312607246443,
                   -0.8348555375888504, -0.9050279349495587]])
    exact = ExactGeometry(model, spheres)
    k = exact.pair_names.index("base_link/j1_module ~ link2/link2_tube")
    assert exact.distances(q)[0, k] == pytest.approx(-0.0371, abs=1e-4)
    assert exact.pair_collisions(q)[0, k] and exact.collides(q)[0]
    assert shipped_result.conservativeness.coal_contradictions == 0


def test_ignored_pairs_are_judged_and_exact_pairs_protect_them(shipped, urdf_dir):
    """An ignored pair that can collide shows up as missed collisions (the hole issue 12
    closes); checked as an exact pair instead, nothing is missed."""
    import dataclasses

    from modelctl.safety.rules import ExactPairs
    model, _ = shipped
    settings = load_config(urdf_dir / "schunk_5dof.urdf", required=True).safety.self_collision
    pair = ("base_link", "link3")
    Q = model.sample(np.random.default_rng(5), 800)
    ignoring = SphereModel.from_settings(model, dataclasses.replace(settings, ignore=(pair,)))
    v = verify(model, ignoring, Q, distance_samples=10, crosscheck_samples=5, ignore=(pair,))
    assert v.missed > 0 and set(v.missed_by_pair) == {"base_link-link3"}
    assert "base_link-link3" in v.judged_pairs and not v.always_ignored
    exact = dataclasses.replace(settings, exact=(pair,))
    spheres = SphereModel.from_settings(model, exact)
    assert pair not in spheres.body_pairs
    rule = ExactPairs(model, (pair,), exact.exact_distance)
    v = verify(model, spheres, Q, distance_samples=10, crosscheck_samples=5, exact_pairs=rule)
    assert v.missed == 0 and v.exact_rejections > 0 and v.exact_pairs == ("base_link-link3",)
    # on configurations where the ignored pair always collides, it is not judged
    hits = ExactGeometry(model, body_pairs=(pair,)).collides(Q)
    assert 5 < np.count_nonzero(hits) < len(Q)
    v = verify(model, ignoring, Q[hits], distance_samples=5, crosscheck_samples=2,
               ignore=(pair,))
    assert v.always_ignored == ("base_link-link3",) and v.missed == 0
    assert "base_link-link3" not in v.judged_pairs
