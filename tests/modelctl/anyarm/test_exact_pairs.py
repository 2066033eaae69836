"""The exact-pair rule (issues 12, 21): its margin against coal on the meshes and on the
same convex pieces, the pieces' soundness, its rows against finite differences, and the
errors of bad ``exact`` and ``[[self_collision.pieces]]`` entries."""

from __future__ import annotations

import shutil

import coal
import numpy as np
import pinocchio as pin
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st
from scipy.spatial import ConvexHull

from modelctl.config import load_config
from modelctl.errors import ConfigError
from modelctl.model import RobotModel
from modelctl.safety.guard import SafetyGuard
from modelctl.safety.rules import ExactPairs
from modelctl.safety.rules.exact_pairs import CUTOFF, TOLERANCE
from modelctl.safety.spheres import SphereModel
from modelctl.safety.state import SafetyState
from modelctl.safety.surfaces import surfaces
from tests.modelctl.safety.test_convex import inside_some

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


@pytest.fixture(scope="module")
def ur5_rule(ur5):
    """The rule with its meshes split here (as ``spheres fit`` splits them)."""
    return ExactPairs(ur5, UR5_PAIRS, BUFFER)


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


def coal_piece_distances(model: RobotModel, rule: ExactPairs, q: np.ndarray) -> np.ndarray:
    """(P,) per element pair: coal's distance between the two elements' pieces (each a coal
    convex hull of the piece's vertices, placed by Pinocchio), the smallest over the piece
    pairs: what the rule's GJK computes, by other code."""
    data = model.pin.createData()
    pin.forwardKinematics(model.pin, data, model.to_pinocchio(q))
    shapes = {}
    for k, e in rule.elements.items():
        shapes[k] = []
        for p in e.pieces:
            assert p.kind == 0 and p.radius == 0.0      # these arms: polytopes only
            v = p.vertices
            hull = ConvexHull(v)
            verts = coal.StdVec_Vec3s()
            verts.extend(list(v))
            tris = coal.StdVec_Triangle()
            for t in hull.simplices:
                tris.append(coal.Triangle(int(t[0]), int(t[1]), int(t[2])))
            shapes[k].append((coal.Convex(verts, tris), p.joint))
    out = np.empty(rule.rows)
    for r, (a, b) in enumerate(rule.geometry_pairs):
        best = np.inf
        for sa, ja in shapes[a]:
            for sb, jb in shapes[b]:
                req, res = coal.DistanceRequest(), coal.DistanceResult()
                Ma, Mb = data.oMi[ja], data.oMi[jb]
                d = coal.distance(sa, coal.Transform3s(Ma.rotation, Ma.translation), sb,
                                  coal.Transform3s(Mb.rotation, Mb.translation), req, res)
                best = min(best, d)
        out[r] = best
    return out


def test_margin_never_exceeds_the_mesh_distance(ur5, ur5_rule):
    rule = ur5_rule
    assert rule.body_pairs == UR5_PAIRS and rule.rows == 4   # wrist 3 has a mesh and a box
    assert max(len(e.pieces) for e in rule.elements.values()) > 1     # split meshes
    Q = ur5.sample(np.random.default_rng(4), 300)
    m = rule.batch_margin(Q)
    d = coal_distances(ur5, rule, Q).min(axis=1) - BUFFER - TOLERANCE
    assert np.all(m <= d + 1e-9)                   # never more apart than the geometry
    close = d < 0.0
    assert 10 < np.count_nonzero(close) < 290      # both sides are exercised
    assert np.all(m[close] < 0.0)                  # every collision is refused
    # the pieces follow the mesh: few refusals where the meshes are apart, and fewer than
    # one hull per element gives (each piece lies inside its element's hull)
    hull = ExactPairs(ur5, UR5_PAIRS, BUFFER, pieces=False).batch_margin(Q)
    cap = CUTOFF - TOLERANCE - 1e-6          # beyond the cutoff both are loose lower bounds
    assert np.all(np.minimum(hull, cap) <= np.minimum(m, cap) + 1e-9)
    false_pieces = np.count_nonzero((m < 0) & ~close)
    false_hull = np.count_nonzero((hull < 0) & ~close)
    assert false_pieces < false_hull and false_pieces <= 0.05 * len(Q)


def test_gjk_matches_coal_on_the_same_pieces(ur5, ur5_rule):
    """Below the cutoff the rule's bound is coal's distance between the same convex pieces
    (to GJK's tolerance); beyond it, never more than coal's."""
    state = SafetyState(ur5, None)
    checked = 0
    for q in ur5.sample(np.random.default_rng(11), 40):
        ur5_rule.evaluate(q, state.evaluate(q, q, 0.01).placements)
        ref = coal_piece_distances(ur5, ur5_rule, q)
        got = ur5_rule.distances
        assert np.all(got <= np.maximum(ref, 0.0) + 1e-6)     # coal: < 0 when deeper
        near = ref < BUFFER + CUTOFF - 1e-4
        np.testing.assert_allclose(got[near], np.maximum(ref[near], 0.0), atol=1e-5)
        checked += int(near.sum())
    assert checked >= 5


def test_pieces_contain_their_meshes(ur5, panda):
    """Random points of every triangle of every mesh lie inside one of its pieces, so the
    pieces' distance is never more than the surfaces'."""
    rng = np.random.default_rng(0)
    for model, pairs in ((ur5, UR5_PAIRS), (panda, PANDA_PAIRS)):
        rule = ExactPairs(model, pairs, BUFFER)
        by_index = {s.index: s for s in surfaces(model)}
        meshes = 0
        for k, e in rule.elements.items():
            s = by_index[k]
            if s.kind != "mesh":
                continue
            meshes += 1
            w = rng.dirichlet(np.ones(3), size=len(s.triangles))
            points = np.einsum("tk,tkx->tx", w, s.triangles)
            assert inside_some(np.vstack([points, s.triangles.reshape(-1, 3)]),
                                e.pieces).all(), e.name
        assert meshes >= 3


@settings(max_examples=30, deadline=None)
@given(seed=st.integers(0, 2**31 - 1))
def test_piece_distance_never_exceeds_mesh_distance(ur5, ur5_rule, seed):
    q = ur5.sample(np.random.default_rng(seed), 1)
    ur5_rule.batch_margin(q)
    state = SafetyState(ur5, None)
    ur5_rule.evaluate(q[0], state.evaluate(q[0], q[0], 0.01).placements)
    exact = coal_distances(ur5, ur5_rule, q)[0]
    assert np.all(ur5_rule.distances <= exact + TOLERANCE)


def _rows(rule: ExactPairs, state: SafetyState) -> np.ndarray:
    G, h = np.zeros((rule.rows, state.q.shape[0])), np.zeros(rule.rows)
    rule.linearize(state, G, h, 0.0)
    np.testing.assert_allclose(h, rule.margins)
    return G


def _fd(rule: ExactPairs, state: SafetyState, q: np.ndarray, eps: float) -> np.ndarray:
    fd = np.zeros((rule.rows, q.shape[0]))
    for i in range(q.shape[0]):
        dq = np.zeros(q.shape[0])
        dq[i] = eps
        rule.evaluate(q + dq, state.evaluate(q + dq, q, 0.01).placements)
        up = rule.distances.copy()
        rule.evaluate(q - dq, state.evaluate(q - dq, q, 0.01).placements)
        fd[:, i] = (up - rule.distances) / (2 * eps)
    return fd


def _check_rows(model: RobotModel, rule: ExactPairs, seed: int, minimum: float) -> int:
    """Rows against central differences of each element pair's distance, where the pair
    is apart by ``minimum`` but within the cutoff (beyond it the bound is a sphere distance
    or a GJK run stopped early, not the distance) and the distance is smooth there (two
    step sizes agree: no switch of the closest piece or feature inside the step)."""
    state = SafetyState(model, None)
    rng = np.random.default_rng(seed)
    checked = 0
    for q in model.sample(rng, 200):
        state.evaluate(q, q, 0.01)
        rule.margin(state)
        rows = (rule.distances >= minimum) & (rule.distances < BUFFER + CUTOFF - 1e-3)
        if not rows.any():
            continue
        G = _rows(rule, state)
        # steps well above GJK's tolerance (1e-7 m), whose noise they divide
        fd, fd2 = _fd(rule, state, q, 1e-4), _fd(rule, state, q, 2e-4)
        rows &= np.isclose(fd, fd2, atol=2e-3).all(axis=1)
        # G dq <= margin - tighten: G is minus the distance's gradient
        np.testing.assert_allclose(G[rows], -fd[rows], atol=3e-3)
        checked += int(rows.sum())
    return checked


def test_rows_match_finite_differences(ur5, ur5_rule):
    assert _check_rows(ur5, ur5_rule, 7, 0.006) >= 5


def test_rows_follow_the_mimic_finger(panda):
    """The finger joint's column: both fingers move apart (finger 2 mimics finger 1)."""
    assert _check_rows(panda, ExactPairs(panda, PANDA_PAIRS, BUFFER), 8, 0.003) >= 5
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


def test_pieces_of_an_unknown_element(arm):
    from modelctl.safety.rules.exact_pairs import joint_frame_cuts
    from modelctl.safety.settings import PieceSpec
    with pytest.raises(ConfigError, match=r"arm\.toml: \[\[self_collision\.pieces\]\] #1 names "
                       r"element 'link3/nope', which the URDF does not have; known: .*link3/"
                       ) as err:
        joint_frame_cuts(arm, [PieceSpec("link3/nope", 0.01)], "arm.toml")
    assert "\n" not in str(err.value)
