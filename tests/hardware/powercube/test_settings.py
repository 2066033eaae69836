"""The [arm] section: defaults, one-line errors, the joint map for a monitor, and the atomic
rewrite of the signs that keeps every comment."""

from __future__ import annotations

import tomllib
from pathlib import Path

import pytest

from hardware.jointmap import JointMap
from hardware.powercube.settings import (
    SettingsError,
    read_arm_settings,
    read_joint_map,
    write_signs,
)
from modelctl.config import load_config
from modelctl.resources import ARM_URDF, shipped_urdf


def test_shipped_section_is_valid_and_identity() -> None:
    urdf = shipped_urdf(ARM_URDF)
    s = read_arm_settings(Path(urdf).with_suffix(".toml"))
    assert s.joint_ids == (1, 2, 3, 4, 5) and s.gripper_id == 6 and s.init == "ESD:2,1000"
    assert s.map.is_identity and s.directions_checked is None
    load_config(urdf)  # modelctl's reader knows the section


def test_missing_file_gives_defaults(tmp_path: Path) -> None:
    assert read_arm_settings(tmp_path / "none.toml").map == JointMap.identity(5)


@pytest.mark.parametrize(("body", "match"), [
    ("signs = [1, 1]", r"\[arm\] signs = \[1, 1\]: give one value per joint \(5"),
    ("signs = [1, 1, 2, 1, 1]", r"joint 3: sign 2 must be \+1 or -1"),
    ("offsets = [0, 0, 0, 0, 'x']", "offset 'x' must be a finite number"),
    ("joint_ids = [1, 1]", "contains duplicates"),
    ("gripper_id = 3", "also in joint_ids"),
    ("rate_hz = 0", "rate_hz = 0"),
    ("speed = 1", "unknown key"),
])
def test_one_line_errors(tmp_path: Path, body: str, match: str) -> None:
    path = tmp_path / "arm.toml"
    path.write_text(f"[arm]\n{body}\n")
    with pytest.raises(SettingsError, match=match) as info:
        read_arm_settings(path)
    assert "\n" not in str(info.value) and str(path) in str(info.value)


def test_joint_map_for_a_monitor(tmp_path: Path) -> None:
    path = tmp_path / "arm.toml"
    path.write_text("[arm]\nsigns = [1, -1, 1, 1, 1]\noffsets = [0, 0.1, 0, 0, 0]\n")
    jm = read_joint_map(path)
    assert jm.signs == (1, -1, 1, 1, 1) and jm.offsets[1] == 0.1
    assert jm.joint_to_model(1, 0.2) == pytest.approx(-0.1)


def test_write_signs_keeps_comments_and_is_atomic(tmp_path: Path) -> None:
    path = tmp_path / "arm.toml"
    text = ("# top comment\n[model]\ntool_frame = \"tcp\"\n\n[arm]  # the arm\n"
            "init = \"ESD:2,1000\"  # bus\nsigns = [1, 1, 1, 1, 1]  # learned\n\n[limits]\n"
            "margin = 0.01\n")
    path.write_text(text)
    write_signs(path, (1, -1, 1, 1, 1), "2026-12-15")
    new = path.read_text()
    assert "# top comment" in new and "# bus" in new
    assert "signs = [1, -1, 1, 1, 1]  # learned" in new
    raw = tomllib.loads(new)
    assert raw["arm"]["directions_checked"] == "2026-12-15" and raw["limits"]["margin"] == 0.01
    assert sorted(p.name for p in tmp_path.iterdir()) == ["arm.toml"]  # no temp file left


def test_write_signs_appends_a_missing_section(tmp_path: Path) -> None:
    path = tmp_path / "arm.toml"
    path.write_text("[model]\ntool_frame = \"tcp\"\n")
    write_signs(path, (-1, 1, 1, 1, 1), "2026-12-15")
    assert read_arm_settings(path).map.signs == (-1, 1, 1, 1, 1)


def test_write_signs_never_writes_a_bad_file(tmp_path: Path) -> None:
    path = tmp_path / "arm.toml"
    path.write_text("[arm]\njoint_ids = [1, 2]\n")
    with pytest.raises(SettingsError):
        write_signs(path, (1, 1, 1), "2026-12-15")
    assert path.read_text() == "[arm]\njoint_ids = [1, 2]\n"


def test_arm_config_from_settings_and_model_limits(tmp_path: Path) -> None:
    path = tmp_path / "arm.toml"
    path.write_text("[arm]\ninit = \"SOCKETCAN:can0,500\"\nsigns = [1, -1, 1, 1, 1]\n"
                    "gripper_id = 7\nrate_hz = 50\n")
    cfg = read_arm_settings(path).arm_config([-1.0] * 5, [1.0, 2.0, 1.0, 1.0, 1.0],
                                             [0.4] * 5, horizon=0.02)
    assert cfg.init == "SOCKETCAN:can0,500" and cfg.gripper_id == 7 and cfg.rate_hz == 50.0
    assert cfg.map.signs == (1, -1, 1, 1, 1) and cfg.horizon == 0.02
    assert cfg.joint_limits[1].max_pos == 2.0 and cfg.joint_limits[1].max_vel == 0.4
