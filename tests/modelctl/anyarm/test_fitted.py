"""spheres fit + verification on the UR5 and the Panda; the guard judged by exact geometry."""

from __future__ import annotations

import numpy as np
from hypothesis import given, settings
from hypothesis import strategies as st

from modelctl.config import load_config
from modelctl.model import forward
from modelctl.safety.enclosure import check_enclosure
from modelctl.safety.guard import SafetyGuard
from modelctl.safety.surfaces import surfaces
from modelctl.safety.verify import ExactGeometry, verify

#: small in tests; the recorded runs use 20,000 (docs/performance.md)
VERIFY_SAMPLES = 600


def test_fitted_model_is_certified_and_misses_nothing(fitted):
    _, _, model, spheres = fitted
    enclosure = check_enclosure(model, spheres)
    assert all(e.ok for e in enclosure), [e for e in enclosure if not e.ok]
    assert {e.kind for e in enclosure} >= {"mesh"}
    Q = model.sample(np.random.default_rng(21), VERIFY_SAMPLES)
    v = verify(model, spheres, Q, distance_samples=40, crosscheck_samples=10)
    assert v.missed == 0
    assert v.conservativeness.violations == 0
    assert 0.0 <= v.false_alarm_rate < 1.0          # reported; recorded in the docs


def test_fitted_toml_is_readable_and_editable(fitted):
    _, urdf, model, spheres = fitted
    text = urdf.with_suffix(".toml").read_text()
    assert "[self_collision]" in text and "CHECK" in text and "samples" in text
    cfg = load_config(urdf, required=True)
    assert cfg.safety.table is not None and cfg.model.tool_frame == model.end_link()
    assert spheres.size == sum(len(s.radii) for s in cfg.safety.self_collision.spheres)


class Judge:
    """Exact geometry (coal) and mesh vertices against the table: never the spheres."""

    def __init__(self, model, spheres, z_min) -> None:
        self.model, self.exact, self.z_min = model, ExactGeometry(model, spheres), z_min
        self.surfaces = [s for s in surfaces(model) if s.joint != 0]
        self.ws = model.workspace()

    def self_collision(self, q: np.ndarray) -> bool:
        return bool(self.exact.collides(q[None, :])[0])

    def lowest(self, q: np.ndarray) -> float:
        forward(self.model, self.ws, q)
        low = np.inf
        for s in self.surfaces:
            M = self.ws.data.oMi[s.joint]
            pts = s.triangles.reshape(-1, 3) @ np.array(M.rotation).T + np.array(M.translation)
            low = min(low, float(pts[:, 2].min()))
        return low


def _setup(fitted):
    name, urdf, model, spheres = fitted
    cfg = load_config(urdf, required=True)
    guard = SafetyGuard.from_config(model, cfg, qp=True)
    judge = Judge(model, spheres, cfg.safety.table.height)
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
        assert judge.lowest(sent) >= judge.z_min - 1e-9
        assert model.within_limits(sent, 1e-9)
    else:
        np.testing.assert_array_equal(sent, q0)


_CACHE: dict[str, tuple] = {}


def _setup_cached(fitted):
    if fitted[0] not in _CACHE:
        _CACHE[fitted[0]] = _setup(fitted)
    return _CACHE[fitted[0]]
