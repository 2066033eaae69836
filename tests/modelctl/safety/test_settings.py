"""The safety sections of the configuration: checked at load, one line per problem."""

from __future__ import annotations

import shutil

import pytest

from modelctl.config import load_config
from modelctl.errors import ConfigError
from modelctl.model import RobotModel
from modelctl.safety.guard import SafetyGuard


def test_shipped_safety_settings(arm_config):
    s = arm_config.safety
    assert s.table.z_min == pytest.approx(0.01)
    assert s.table.points == ("tcp", "cutter_tip")
    assert s.self_collision.buffer == 0.005 and len(s.self_collision.spheres) == 12
    assert s.guard.qp is False and s.guard.solver == "active_set"


#: a valid [self_collision] with one sphere, for entries that follow it
_SPHERE = ("[self_collision]\n[[self_collision.spheres]]\nlink = 'link3'\nradius = 0.1\n"
           "centres = [[0, 0, 0]]\n")


@pytest.mark.parametrize("extra, fragment", [
    ("[table]\nheight = 'low'\n", "[table] height = 'low' must be a number"),
    ("[table]\nmargin = -1\n", "must be at least 0"),
    ("[limits]\nvelocity_scale = 0\n", "must be a positive finite number"),
    ("[guard]\nqp = 'yes'\n", "must be true or false"),
    ("[guard]\nweights = [1, -2]\n", "weights must be a list of positive numbers"),
    ("[guard]\npairs_in_qp = 0\n", "must be a whole number >= 1"),
    ("[self_collision]\nbuffer = 0.01\n", "has no [[self_collision.spheres]]"),
    ("[self_collision]\n[[self_collision.spheres]]\nradius = 0.1\n", "needs either geometry"),
    ("[self_collision]\n[[self_collision.spheres]]\ngeometry = 'link3/link3_tube'\n",
     "give radius"),
    ("[self_collision]\n[[self_collision.spheres]]\nlink = 'link3'\nradius = 0.1\n",
     "centres must be a non-empty list"),
    ("[self_collision]\nignore = ['link2']\n[[self_collision.spheres]]\nlink = 'link3'\n"
     "radius = 0.1\ncentres = [[0, 0, 0]]\n", "ignore must be a list of"),
    (_SPHERE + "[[self_collision.pieces]]\nelement = 'link3/x'\nedge = 0.01\n"
     "cuts = [[1, 1.0, 0.0, 0.0, 0.0]]\n", "(link3/x) cuts must be a list of [piece, nx, ny,"),
    (_SPHERE + "[[self_collision.pieces]]\nelement = 'link3/x'\nedge = 0.01\n"
     "cuts = [[0, 0.0, 0.0, 0.0, 0.1]]\n", "and n not zero; re-run modelctl spheres fit"),
    (_SPHERE + "[[self_collision.pieces]]\nelement = 'link3/x'\nedge = -1\n",
     "edge = -1.0 must be a positive"),
])
def test_bad_safety_settings(tmp_path, urdf_dir, extra, fragment):
    urdf = tmp_path / "arm.urdf"
    shutil.copy(urdf_dir / "schunk_5dof.urdf", urdf)
    (tmp_path / "arm.toml").write_text(extra)
    with pytest.raises(ConfigError) as info:
        load_config(urdf)
    assert fragment in str(info.value) and "\n" not in str(info.value)


@pytest.mark.parametrize("extra, fragment", [
    ("[table]\npoints = ['tool0']\n", "has no frame 'tool0'"),
    ("[self_collision]\n[[self_collision.spheres]]\ngeometry = 'link3/tube'\nradius = 0.1\n",
     "no collision geometry 'link3/tube'"),
    ("[self_collision]\n[[self_collision.spheres]]\nlink = 'link9'\nradius = 0.1\n"
     "centres = [[0, 0, 0]]\n", "has no link 'link9'"),
    ("[limits]\nmargin = 2.0\n", "leaves no range"),
])
def test_names_are_checked_against_the_urdf(tmp_path, urdf_dir, extra, fragment):
    urdf = tmp_path / "arm.urdf"
    shutil.copy(urdf_dir / "schunk_5dof.urdf", urdf)
    (tmp_path / "arm.toml").write_text(extra)
    model = RobotModel.from_urdf(urdf)
    with pytest.raises(Exception) as info:
        SafetyGuard.from_config(model, load_config(urdf))
    assert fragment in str(info.value) and "\n" not in str(info.value)


def test_a_urdf_without_configuration_gets_a_tool_table_check(tmp_path, urdf_dir):
    urdf = tmp_path / "arm.urdf"
    shutil.copy(urdf_dir / "schunk_5dof.urdf", urdf)
    model = RobotModel.from_urdf(urdf)
    guard = SafetyGuard.from_config(model, load_config(urdf))
    assert [r.name for r in guard.rules] == ["joint_limits", "velocity", "table"]


def test_exact_pairs_and_their_safety_distance(tmp_path, urdf_dir):
    urdf = tmp_path / "arm.urdf"
    shutil.copy(urdf_dir / "schunk_5dof.urdf", urdf)
    spheres = "[[self_collision.spheres]]\nlink = 'link3'\nradius = 0.1\ncentres = [[0, 0, 0]]\n"
    (tmp_path / "arm.toml").write_text(
        "[self_collision]\nbuffer = 0.004\nexact = [['base_link', 'link3']]\n" + spheres)
    sc = load_config(urdf).safety.self_collision
    assert sc.exact == (("base_link", "link3"),) and sc.exact_distance == 0.004  # = buffer
    (tmp_path / "arm.toml").write_text(
        "[self_collision]\nexact_buffer = 0.002\nexact = [['base_link', 'link3']]\n" + spheres)
    sc = load_config(urdf).safety.self_collision
    assert sc.buffer == 0.005 and sc.exact_distance == 0.002
    (tmp_path / "arm.toml").write_text(
        "[self_collision]\nexact = [['base_link', 'link3'], ['link3', 'link9']]\n" + spheres)
    with pytest.raises(ConfigError) as info:
        SafetyGuard.from_config(RobotModel.from_urdf(urdf), load_config(urdf))
    assert str(info.value) == (f"{tmp_path / 'arm.toml'}: [self_collision] exact names link "
                               "'link9', which the URDF does not have; correct the name or "
                               "remove the pair")
