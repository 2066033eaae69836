"""The enclosure certificate: the shipped spheres enclose every primitive, shrunk ones not."""

from __future__ import annotations

import math
import shutil
from pathlib import Path

import numpy as np
import pytest

from modelctl.config import load_config
from modelctl.model import RobotModel
from modelctl.safety.enclosure import (
    TOLERANCE,
    certify,
    check_enclosure,
    closest_point,
    depth_function,
    worst_by_link,
)
from modelctl.safety.geometry import Primitive, primitives
from modelctl.safety.spheres import SphereModel

# the J1 module's flat-top cover (issue 10, part 4; was radius 0.065 by eq. 8.1)
J1_ENTRY = ('link = "base_link"\ncentres = [[0.0, 0.0, 0.014], [0.0, 0.0, 0.094]]\n'
            'radii = [0.0600, 0.0888]')
J1_SHRUNK = ('link = "base_link"\ncentres = [[0.0, 0.0, 0.0289], [0.0, 0.0, 0.08], '
             '[0.0, 0.0, 0.1311]]\nradius = 0.030')


def variant(tmp_path: Path, urdf_dir: Path, old: str, new: str) -> Path:
    """A copy of the shipped arm whose toml has ``old`` replaced by ``new``."""
    text = (urdf_dir / "schunk_5dof.toml").read_text()
    assert old in text, "the shipped toml changed; update the test's entry"
    shutil.copy(urdf_dir / "schunk_5dof.urdf", tmp_path / "arm.urdf")
    (tmp_path / "arm.toml").write_text(text.replace(old, new))
    return tmp_path / "arm.urdf"


def sphere_model(urdf: Path) -> tuple[RobotModel, SphereModel]:
    model = RobotModel.from_urdf(urdf)
    cfg = load_config(urdf, required=True)
    return model, SphereModel.from_settings(model, cfg.safety.self_collision, cfg.path)


def prim(kind: str, size: tuple[float, ...]) -> Primitive:
    return Primitive(name=f"test/{kind}", link="test", joint=1, index=0, kind=kind, size=size,
                     rotation=np.eye(3), translation=np.zeros(3))


@pytest.fixture(scope="module")
def shipped(urdf_dir):
    return sphere_model(urdf_dir / "schunk_5dof.urdf")


def test_shipped_model_encloses_every_primitive(shipped):
    model, spheres = shipped
    results = check_enclosure(model, spheres)
    assert [r.name for r in results] == [o.name for o in model.geometry.geometryObjects]
    clearance = 0.002
    for r in results:
        assert r.ok and r.status == "enclosed", r
        assert r.counterexample is None
        assert r.bound <= 0.0
        # the covering promises every point `clearance` deep; the search finds the rim
        assert r.slack <= r.bound <= r.slack + TOLERANCE
        assert r.slack <= -clearance + 1e-9
        assert r.slack >= -0.01
    slack = worst_by_link(results)
    assert set(slack) == {"base_link", "link1", "link2", "link3", "link4", "link5"}
    # eq. 8.1 covers are exactly `clearance` deep at their rims; the J1 module's explicit
    # flat-top cover (issue 10, part 4) lies deeper (its centres are rounded to 0.1 mm)
    assert all(s == pytest.approx(-clearance, abs=2e-5)
               for link, s in slack.items() if link != "base_link")
    assert -clearance - 0.001 <= slack["base_link"] <= -clearance


@pytest.mark.parametrize("kind, size", [("box", (0.05, 0.02, 0.01)),
                                        ("cylinder", (0.04, 0.03)), ("sphere", (0.03,))])
@pytest.mark.parametrize("margin", [1e-3, -1e-3])
def test_one_sphere_around_the_centre_is_exact(kind, size, margin):
    """One sphere about the centre: the shallowest point is the farthest corner or rim.

    (A concentric sphere has a whole surface of shallowest points; the search then stops
    at its cube budget with a looser, still valid, bound.)
    """
    p = prim(kind, size)
    r = p.circumradius() + margin
    result = certify(p, np.zeros((1, 3)), np.array([r]))
    assert result.slack == pytest.approx(-margin, abs=TOLERANCE)
    assert result.slack <= result.bound
    if kind != "sphere":
        assert result.bound <= result.slack + TOLERANCE + 1e-12
    if margin > 0:
        assert result.status == "enclosed" and result.ok and result.counterexample is None
    else:
        assert result.status == "not enclosed" and not result.ok
        x = np.array(result.counterexample)[None, :]
        assert np.allclose(closest_point(p, x), x, atol=1e-12)        # a point of the solid
        assert np.linalg.norm(x) > r


def test_random_coverings_agree_with_dense_sampling():
    """Whatever the verdict, dense random points of the solid confirm it."""
    rng = np.random.default_rng(7)
    for _ in range(12):
        p = prim("box", tuple(rng.uniform(0.01, 0.05, 3))) if rng.uniform() < 0.5 else \
            prim("cylinder", (rng.uniform(0.01, 0.05), rng.uniform(0.01, 0.06)))
        centres = rng.uniform(-1, 1, (4, 3)) * p.half_extents() * 0.8
        radii = rng.uniform(0.6, 1.1, 4) * p.circumradius()
        result = certify(p, centres, radii, tolerance=1e-4, min_size=5e-5)
        pts = rng.uniform(-1, 1, (200_000, 3)) * p.half_extents()
        pts = pts[p.contains(pts)]
        f = depth_function(pts, centres, radii)
        assert f.max() <= result.bound + 1e-12              # the bound holds everywhere
        assert result.slack >= f.max() - 1e-4 - 1e-3       # the search found the worst
        if result.status == "enclosed":
            assert f.max() <= 0.0
        elif result.status == "not enclosed":
            x = np.array(result.counterexample)[None, :]
            assert np.allclose(closest_point(p, x), x, atol=1e-12)
            assert depth_function(x, centres, radii)[0] > 0.0


def test_shrunk_sphere_is_not_enclosed(tmp_path, urdf_dir):
    model, spheres = sphere_model(variant(tmp_path, urdf_dir, J1_ENTRY, J1_SHRUNK))
    results = {r.name: r for r in check_enclosure(model, spheres)}
    bad = results.pop("base_link/j1_module")
    assert bad.status == "not enclosed" and not bad.ok
    # the shallowest point is on the bottom rim: radius 0.056 m, 0.0289 m below a centre
    assert bad.slack == pytest.approx(math.hypot(0.056, 0.0289) - 0.030, abs=TOLERANCE)
    j1 = next(p for p in primitives(model) if p.name == "base_link/j1_module")
    x = np.array(bad.counterexample)
    local = (x - j1.translation) @ j1.rotation
    assert j1.contains(local[None, :] * (1 - 1e-9))[0]
    mine = spheres.joints == 0
    assert depth_function(x[None, :], spheres.local[mine], spheres.radii[mine])[0] > 0.02
    assert all(r.ok for r in results.values())


def test_geometry_without_its_own_entry_is_caught(tmp_path, urdf_dir):
    """Dropping the cutter's spheres leaves it sticking out of link5's other spheres."""
    entry = '[[self_collision.spheres]]\ngeometry = "link5/cutter"\nradius = 0.024\n'
    model, spheres = sphere_model(variant(tmp_path, urdf_dir, entry, ""))
    results = {r.name: r for r in check_enclosure(model, spheres)}
    assert results["link5/cutter"].status == "not enclosed"
    # link5 keeps the F/T sensor's 1, the tool box's 4 and the fingers' 2 spheres
    assert results["link5/cutter"].spheres == 1 + 4 + 2
    assert math.isfinite(results["link5/cutter"].slack)
