"""spheres fit + verification on the UR5, the Panda and the shipped arm; the guard judged by
exact geometry on every link pair not joined by a joint."""

from __future__ import annotations

import numpy as np
import pinocchio as pin
from hypothesis import given, settings
from hypothesis import strategies as st

from modelctl.config import load_config
from modelctl.model import forward
from modelctl.safety.convex import fit_pieces
from modelctl.safety.enclosure import check_enclosure
from modelctl.safety.guard import SafetyGuard
from modelctl.safety.rules import ExactPairs
from modelctl.safety.spheres import body_names
from modelctl.safety.surfaces import surfaces
from modelctl.safety.verify import verify

from .conftest import SHIPPED

#: small in tests; the recorded runs use 20,000 (docs/performance.md)
VERIFY_SAMPLES = 600


#: configurations the judge samples to find the pairs in collision in every one of them
ALWAYS_SAMPLES = 300


def test_fitted_model_is_certified_and_misses_nothing(fitted):
    name, urdf, model, spheres = fitted
    enclosure = check_enclosure(model, spheres)
    assert all(e.ok for e in enclosure), [e for e in enclosure if not e.ok]
    assert {e.kind for e in enclosure} >= ({"mesh"} if name != SHIPPED else {"cylinder"})
    sc = load_config(urdf, required=True).safety.self_collision
    exact = ExactPairs.from_settings(model, sc) if sc.exact else None
    Q = model.sample(np.random.default_rng(21), VERIFY_SAMPLES)
    v = verify(model, spheres, Q, distance_samples=40, crosscheck_samples=10,
               exact_pairs=exact, ignore=sc.ignore)
    assert v.missed == 0
    assert v.conservativeness.violations == 0
    assert 0.0 <= v.false_alarm_rate < 1.0          # reported; recorded in the docs
    # every pair not joined by a joint is judged, but those always in collision
    assert len(v.judged_pairs) + len(v.always_ignored) == len(separable(model))


def test_fit_checks_the_unresolvable_pairs_exactly(fitted):
    """The pairs the spheres cannot tell apart are in `exact`, none of them in `ignore`."""
    name, urdf, _, spheres = fitted
    sc = load_config(urdf, required=True).safety.self_collision
    expected = {"ur5": {frozenset(("forearm_link", "wrist_2_link"))},
                "panda": {frozenset(("panda_link5", "panda_link7"))}, SHIPPED: set()}[name]
    assert expected <= {frozenset(p) for p in sc.exact}
    assert not {frozenset(p) for p in sc.exact} & {frozenset(p) for p in sc.ignore}
    assert not {frozenset(p) for p in sc.exact} & {frozenset(p) for p in spheres.body_pairs}


def test_fitted_toml_is_readable_and_editable(fitted):
    name, urdf, model, spheres = fitted
    text = urdf.with_suffix(".toml").read_text()
    assert "[self_collision]" in text and "samples" in text
    cfg = load_config(urdf, required=True)
    assert cfg.safety.table is not None
    if name != SHIPPED:           # the shipped [model] and [table] are kept as they were
        assert "CHECK" in text and cfg.model.tool_frame == model.end_link()
    assert spheres.size == sum(len(s.radii) for s in cfg.safety.self_collision.spheres)


def test_stored_pieces_are_the_fitted_ones(fitted):
    """The pieces the guard builds from the stored cuts (link frame, in the .toml) are the
    ones the fit cut (joint frame): every mesh of an exact pair, split again here."""
    _, urdf, model, _ = fitted
    sc = load_config(urdf, required=True).safety.self_collision
    if not sc.exact:
        return
    rule = ExactPairs.from_settings(model, sc)
    by_index = {s.index: s for s in surfaces(model)}
    stored = {p.element for p in sc.pieces}
    for k, e in rule.elements.items():
        if by_index[k].kind != "mesh":
            continue
        again = fit_pieces(by_index[k])
        assert len(e.pieces) == len(again.pieces), e.name
        assert (len(again.pieces) > 1) == (e.name in stored)
        for p, q in zip(e.pieces, again.pieces, strict=True):
            np.testing.assert_allclose(np.sort(p.vertices, axis=0),
                                       np.sort(q.vertices, axis=0), atol=1e-9)


def separable(model) -> list[tuple[int, int]]:
    """Joint (body) pairs that carry collision geometry and are not parent and child."""
    parents = model.pin.parents
    joints = sorted({int(o.parentJoint) for o in model.geometry.geometryObjects})
    return [(a, b) for i, a in enumerate(joints) for b in joints[i + 1:]
            if parents[a] != b and parents[b] != a]


def pair_geometry(model, body_pairs):
    """A Pinocchio GeometryModel/Data with every element pair of ``body_pairs``."""
    geometry = model.geometry.copy()
    geometry.removeAllCollisionPairs()
    objs = geometry.geometryObjects
    wanted = {frozenset(p) for p in body_pairs}
    owner = []
    for a in range(len(objs)):
        for b in range(a + 1, len(objs)):
            key = frozenset((int(objs[a].parentJoint), int(objs[b].parentJoint)))
            if len(key) == 2 and key in wanted:
                geometry.addCollisionPair(pin.CollisionPair(a, b))
                owner.append(key)
    gdata = pin.GeometryData(geometry)
    for request in gdata.collisionRequests:
        request.enable_contact = True       # coal's boolean-only path misses collisions
    return geometry, gdata, owner


class Judge:
    """Exact geometry (coal) on every pair of bodies not joined by a joint, except those in
    collision in every one of ALWAYS_SAMPLES configurations (found here, not read from the
    .toml), and mesh vertices against the table: never the spheres."""

    def __init__(self, model, z_min) -> None:
        self.model, self.z_min = model, z_min
        self.data = model.pin.createData()
        pairs = separable(model)
        geometry, gdata, owner = pair_geometry(model, pairs)
        hits = {p: 0 for p in map(frozenset, pairs)}
        for q in model.sample(np.random.default_rng(99), ALWAYS_SAMPLES):
            pin.computeCollisions(model.pin, self.data, geometry, gdata,
                                  model.to_pinocchio(q), False)
            for key in {k for k, r in zip(owner, gdata.collisionResults, strict=True)
                        if r.isCollision()}:
                hits[key] += 1
        self.always = {p for p, n in hits.items() if n == ALWAYS_SAMPLES}
        self.judged = [p for p in pairs if frozenset(p) not in self.always]
        self.geometry, self.gdata, _ = pair_geometry(model, self.judged)
        self.surfaces = [s for s in surfaces(model) if s.joint != 0]
        self.ws = model.workspace()

    def self_collision(self, q: np.ndarray) -> bool:
        return bool(pin.computeCollisions(self.model.pin, self.data, self.geometry,
                                          self.gdata, self.model.to_pinocchio(q), True))

    def lowest(self, q: np.ndarray) -> float:
        forward(self.model, self.ws, q)
        low = np.inf
        for s in self.surfaces:
            M = self.ws.data.oMi[s.joint]
            pts = s.triangles.reshape(-1, 3) @ np.array(M.rotation).T + np.array(M.translation)
            low = min(low, float(pts[:, 2].min()))
        return low


def _setup(fitted):
    name, urdf, model, _ = fitted
    cfg = load_config(urdf, required=True)
    guard = SafetyGuard.from_config(model, cfg, qp=True)
    judge = Judge(model, cfg.safety.table.height)
    # the judge sees the pairs the spheres do not check (the exact ones) as well
    joint = {link: j for j, link in enumerate(body_names(model))}
    judged = {frozenset(p) for p in judge.judged}
    assert {frozenset((joint[a], joint[b])) for a, b in cfg.safety.self_collision.exact
            } <= judged
    rng = np.random.default_rng(5)
    starts = []
    for q in model.sample(rng, 400):
        guard.check(q, q, 0.01)
        if guard.verdict.ok:
            starts.append(q)
        if len(starts) == 8:
            break
    assert starts, f"{name}: no accepted configuration in 400 samples"
    return model, guard, judge, starts


@settings(max_examples=25)
@given(data=st.data())
def test_guard_never_sends_collisions_or_below_table(fitted, data):
    model, guard, judge, starts = _setup_cached(fitted)
    q0 = starts[data.draw(st.integers(0, len(starts) - 1))]
    step = np.array(data.draw(st.lists(st.floats(-0.3, 0.3), min_size=model.nv,
                                       max_size=model.nv)))
    out, verdict = guard.filter(q0, q0 + step, 0.2)
    sent = np.array(out)
    if verdict.ok:
        assert not judge.self_collision(sent)
        if fitted[0] != SHIPPED:     # its table rule checks the tool points, not every link
            assert judge.lowest(sent) >= judge.z_min - 1e-9
        assert model.within_limits(sent, 1e-9)
    else:
        np.testing.assert_array_equal(sent, q0)


_CACHE: dict[str, tuple] = {}


def _setup_cached(fitted):
    if fitted[0] not in _CACHE:
        _CACHE[fitted[0]] = _setup(fitted)
    return _CACHE[fitted[0]]
