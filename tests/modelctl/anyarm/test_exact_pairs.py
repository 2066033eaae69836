"""The exact-pair rule (issue 12): its margin against coal, its rows against finite
differences, the hull's soundness, and the errors of bad ``exact`` entries."""

from __future__ import annotations

import shutil

import numpy as np
import pinocchio as pin
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from modelctl.config import load_config
from modelctl.errors import ConfigError
from modelctl.model import RobotModel
from modelctl.safety.guard import SafetyGuard
from modelctl.safety.rules import ExactPairs
from modelctl.safety.rules.exact_pairs import TOLERANCE
from modelctl.safety.spheres import SphereModel
from modelctl.safety.state import SafetyState

from .conftest import ARMS

UR5_PAIRS = (("world", "upper_arm_link"), ("forearm_link", "wrist_2_link"),
             ("wrist_1_link", "wrist_3_link"))
#: the fingers are boxes moved by finger joint 1 and its mimic joint 2
PANDA_PAIRS = (("panda_link5", "panda_link7"), ("panda_leftfinger", "panda_rightfinger"))
BUFFER = 0.005


@pytest.fixture(scope="module")
def ur5(share):
    return RobotModel.from_urdf(share / "example-robot-data" / ARMS["ur5"], [share])


@pytest.fixture(scope="module")
def panda(share):
    return RobotModel.from_urdf(share / "example-robot-data" / ARMS["panda"], [share])


def coal_distances(model: RobotModel, rule: ExactPairs, Q: np.ndarray) -> np.ndarray:
    """(N, P) coal distances of the rule's element pairs on the BVH meshes, through
    Pinocchio's own kinematics and geometry placements (independent of the rule)."""
    geometry = model.geometry.copy()
    geometry.removeAllCollisionPairs()
    for a, b in rule.geometry_pairs:
        geometry.addCollisionPair(pin.CollisionPair(a, b))
    data, gdata = model.pin.createData(), pin.GeometryData(geometry)
    out = np.empty((Q.shape[0], rule.rows))
    for n, q in enumerate(Q):
        pin.computeDistances(model.pin, data, geometry, gdata, model.to_pinocchio(q))
        out[n] = [r.min_distance for r in gdata.distanceResults]
    return out


def test_margin_is_coal_distance_minus_buffer(ur5):
    rule = ExactPairs(ur5, UR5_PAIRS, BUFFER)
    assert rule.body_pairs == UR5_PAIRS and rule.rows == 4   # wrist 3 has a mesh and a box
    assert {rule.elements[k].mesh is None for k in rule.elements} == {True, False}
    Q = ur5.sample(np.random.default_rng(4), 300)
    m = rule.batch_margin(Q)
    d = coal_distances(ur5, rule, Q).min(axis=1) - BUFFER - TOLERANCE
    assert np.all(m <= d + 1e-12)                  # never more apart than the geometry
    close = d < 0.0
    assert 10 < np.count_nonzero(close) < 290      # both sides are exercised
    np.testing.assert_allclose(m[close], d[close], atol=1e-9)
    assert np.array_equal(m >= 0.0, d >= 0.0)
    # hulls alone: faster, conservative, and they reject far more of the apart ones
    hull = ExactPairs(ur5, UR5_PAIRS, BUFFER, meshes=False).batch_margin(Q)
    assert np.all(hull <= m + 1e-9)
    assert np.count_nonzero(hull < 0) > np.count_nonzero(m < 0) + 30


def _hull_planes(hull) -> tuple[np.ndarray, np.ndarray]:
    n = hull.num_normals_and_offsets
    return (np.array([hull.normal(i) for i in range(n)]),
            np.array([hull.offset(i) for i in range(n)]))


def test_hulls_enclose_their_meshes(ur5, panda):
    """Every mesh vertex is inside its hull (n.x + offset <= 0 for every face plane), so
    the hull, convex, holds every face between them too: hull distance <= mesh distance."""
    for model, pairs in ((ur5, UR5_PAIRS), (panda, PANDA_PAIRS)):
        rule = ExactPairs(model, pairs, BUFFER)
        objs = model.geometry.geometryObjects
        meshes = 0
        for k, e in rule.elements.items():
            g = objs[k].geometry
            if not hasattr(g, "num_vertices"):
                continue
            meshes += 1
            N, o = _hull_planes(e.hull)
            V = np.array(g.vertices())
            assert (V @ N.T + o).max() <= 1e-9, e.name
        assert meshes >= 3


@settings(max_examples=30, deadline=None)
@given(seed=st.integers(0, 2**31 - 1))
def test_hull_distance_never_exceeds_mesh_distance(ur5, seed):
    hull = ExactPairs(ur5, UR5_PAIRS, BUFFER, meshes=False)
    q = ur5.sample(np.random.default_rng(seed), 1)
    hull.batch_margin(q)
    exact = coal_distances(ur5, hull, q)[0]
    assert np.all(hull.distances <= exact + TOLERANCE)


def _rows(rule: ExactPairs, state: SafetyState) -> np.ndarray:
    G, h = np.zeros((rule.rows, state.q.shape[0])), np.zeros(rule.rows)
    rule.linearize(state, G, h, 0.0)
    np.testing.assert_allclose(h, rule.margins)
    return G


def _check_rows(model: RobotModel, pairs, seed: int, minimum: float) -> int:
    """Rows against central differences of each element pair's distance, at configurations
    where every pair is apart by ``minimum`` and its stage does not change."""
    rule = ExactPairs(model, pairs, BUFFER)
    state = SafetyState(model, None)
    rng = np.random.default_rng(seed)
    checked, eps = 0, 1e-6
    for q in model.sample(rng, 60):
        state.evaluate(q, q, 0.01)
        rule.margin(state)
        if rule.distances.min() < minimum:
            continue
        stage = rule.on_mesh.copy()
        G = _rows(rule, state)
        fd = np.zeros_like(G)
        stable = True
        for i in range(model.nv):
            dq = np.zeros(model.nv)
            dq[i] = eps
            rule.evaluate(q + dq, state.evaluate(q + dq, q, 0.01).placements)
            up, s_up = rule.distances.copy(), rule.on_mesh.copy()
            rule.evaluate(q - dq, state.evaluate(q - dq, q, 0.01).placements)
            stable &= np.array_equal(s_up, stage) and np.array_equal(rule.on_mesh, stage)
            fd[:, i] = (up - rule.distances) / (2 * eps)
        if not stable:
            continue
        # G dq <= margin - tighten: G is minus the distance's gradient
        np.testing.assert_allclose(G, -fd, atol=2e-4)
        checked += 1
    return checked


def test_rows_match_finite_differences(ur5):
    assert _check_rows(ur5, UR5_PAIRS, 7, 0.006) >= 5


def test_rows_follow_the_mimic_finger(panda):
    """The finger joint's column: both fingers move apart (finger 2 mimics finger 1)."""
    assert _check_rows(panda, PANDA_PAIRS, 8, 0.003) >= 5
    rule = ExactPairs(panda, PANDA_PAIRS[1:], BUFFER)
    state = SafetyState(panda, None)
    q = np.zeros(panda.nv)
    q[3], q[5], q[7] = -1.5, 1.5, 0.02
    state.evaluate(q, q, 0.01)
    rule.margin(state)
    G = _rows(rule, state)
    k = int(np.argmin(rule.distances))
    gap = rule.distances[k]
    # the gap grows twice as fast as finger 1 opens: d gap / d q_finger = 2
    assert G[k, 7] == pytest.approx(-2.0, abs=1e-6)
    q[7] = 0.03
    rule.margin(state.evaluate(q, q, 0.01))
    assert rule.distances.min() == pytest.approx(gap + 0.02, abs=1e-6)


# -- the configuration --------------------------------------------------------------------
@pytest.fixture()
def schunk_copy(urdf_dir, tmp_path):
    shutil.copy(urdf_dir / "schunk_5dof.urdf", tmp_path / "arm.urdf")
    text = (urdf_dir / "schunk_5dof.toml").read_text()
    assert "\n[self_collision]\n" in text

    def write(lines: str, table: float = 0.0):
        out = text.replace("\n[self_collision]\n", f"\n[self_collision]\n{lines}\n", 1)
        (tmp_path / "arm.toml").write_text(out.replace("[table]\nheight = 0.0\n",
                                                       f"[table]\nheight = {table}\n", 1))
        return tmp_path / "arm.urdf"
    return write


def _guard(urdf):
    model = RobotModel.from_urdf(urdf)
    return model, SafetyGuard.from_config(model, load_config(urdf, required=True))


@pytest.mark.parametrize(("lines", "message"), [
    ('exact = [["base_link", "gripper"]]', r"arm\.toml: \[self_collision\] exact names link "
     r"'gripper', which the URDF does not have; correct the name"),
    ('exact = [["base_link", "link1"]]', r"\[self_collision\] exact pairs 'base_link' and "
     r"'link1', which are adjacent.*remove the pair"),
    ('exact = [["base_link", "base_link"]]', r"exact pairs link 'base_link' with itself"),
    ('exact = ["base_link"]', r"exact must be a list of \[\"link_a\", \"link_b\"\] pairs"),
    ('exact = [["base_link", "link3"]]\nignore = [["link3", "base_link"]]',
     r"in both ignore and exact; keep it in exact"),
    ('exact_buffer = -0.001', r"exact_buffer = -0.001 must be at least 0"),
])
def test_bad_exact_entries(schunk_copy, lines, message):
    with pytest.raises(ConfigError, match=message) as err:
        _guard(schunk_copy(lines))
    assert "\n" not in str(err.value)


def test_guard_checks_exact_pairs_instead_of_their_spheres(schunk_copy, arm):
    plain = SafetyGuard.from_config(arm, load_config(arm.urdf.path, required=True))
    assert "exact_pairs" not in [r.name for r in plain.rules]     # the Schunk guard as it was
    # the table far below: configurations that bring link 3 down to the base pass it
    model, guard = _guard(schunk_copy('exact = [["base_link", "link3"]]\nexact_buffer = 0.004',
                                      table=-5.0))
    rule = guard.rules[-1]
    assert isinstance(rule, ExactPairs) and rule.buffer == 0.004
    cfg = load_config(model.urdf.path, required=True)
    spheres = SphereModel.from_settings(model, cfg.safety.self_collision, cfg.path)
    assert ("base_link", "link3") not in spheres.body_pairs
    assert len(spheres.body_pairs) == len(plain.spheres.body_pairs) - 1
    # a configuration where only base_link ~ link3 is too close: the exact rule rejects it
    found = 0
    for q in model.sample(np.random.default_rng(2), 4000):
        verdict = guard.check(q, q, 0.01)
        margins = verdict.as_dict()["margins"]
        others = [v for k, v in margins.items() if k != "exact_pairs" and v is not None]
        if min(others) >= 0.0 and margins["exact_pairs"] < 0.0:
            assert not verdict.ok and verdict.rule == "exact_pairs"
            assert verdict.pair == "base_link-link3" and "base_link/" in verdict.detail
            found += 1
            if found == 3:
                break
    assert found == 3
