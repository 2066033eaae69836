"""The teleoperation settings beside the URDF (``robot.teleop.toml``)."""

from __future__ import annotations

import shutil

import pytest

from modelctl.errors import ConfigError
from modelctl.model import RobotModel
from modelctl.smoothing import EWMA
from modelctl.teleop_settings import load_teleop_settings, teleop_path_for
from strategies.registry import create


def test_the_shipped_settings_build_every_strategy_and_the_filter(arm, urdf_dir):
    s = load_teleop_settings(urdf_dir / "schunk_5dof.urdf", required=True)
    assert s.path == urdf_dir / "schunk_5dof.teleop.toml"
    assert set(s.strategies) == {"ppc", "bpsc", "hybrid", "cartesian"}
    assert EWMA.from_settings(s.smoothing, arm.nv, s.where).alpha.tolist() == \
        [0.02, 0.05, 1.0, 0.05, 0.05]
    for name in s.strategies:
        assert create(name, arm, s.strategy(name), s.where).name == name


def test_path_and_missing_file(tmp_path):
    assert teleop_path_for(tmp_path / "a.urdf") == tmp_path / "a.teleop.toml"
    s = load_teleop_settings(tmp_path / "a.urdf")
    assert s.path is None and s.strategies == {} and s.strategy("ppc") == {}
    with pytest.raises(ConfigError, match="no teleoperation settings beside the URDF"):
        load_teleop_settings(tmp_path / "a.urdf", required=True)


def _write(tmp_path, text):
    (tmp_path / "a.teleop.toml").write_text(text)
    return tmp_path / "a.urdf"


def test_the_loop_sections_are_accepted_raw(tmp_path):
    s = load_teleop_settings(_write(tmp_path, '[loop]\nrate = 100\n[master]\nkind = "sim"\n'
                                    '[scene]\n[[scene.box]]\nsize = [1, 2, 3]\n'))
    assert s.loop == {"rate": 100} and s.master == {"kind": "sim"}
    assert s.scene == {"box": [{"size": [1, 2, 3]}]}


@pytest.mark.parametrize("text, fragment", [
    ("[smoothin]\nalpha = 1\n", "unknown section(s) [smoothin]; known: [smoothing], [strategy]"),
    ("smoothing = 3\n", "smoothing must be a table"),
    ("[strategy]\nppc = 1\n", "strategy.ppc must be a table"),
    ("[loop\n", "not valid TOML"),
])
def test_bad_files_are_one_line(tmp_path, text, fragment):
    with pytest.raises(ConfigError) as exc:
        load_teleop_settings(_write(tmp_path, text))
    assert fragment in str(exc.value) and "\n" not in str(exc.value)
    assert "a.teleop.toml" in str(exc.value)


def test_a_bad_strategy_table_names_the_file(tmp_path, urdf_dir):
    shutil.copy(urdf_dir / "schunk_5dof.urdf", tmp_path / "a.urdf")
    arm = RobotModel.from_urdf(tmp_path / "a.urdf")
    s = load_teleop_settings(_write(tmp_path, "[strategy.bpsc]\nmax_speed = 5.0\n"))
    with pytest.raises(ConfigError) as exc:
        create("bpsc", arm, s.strategy("bpsc"), s.where)
    assert str(exc.value).startswith(f"{tmp_path / 'a.teleop.toml'}: [strategy.bpsc] max_speed")
