"""Configuration beside the URDF: checked at load, one clear line per problem."""

from __future__ import annotations

import shutil

import pytest

from modelctl.config import config_path_for, load_config
from modelctl.errors import ConfigError


def test_shipped_configuration(urdf_dir):
    cfg = load_config(urdf_dir / "schunk_5dof.urdf", required=True)
    assert cfg.model.tool_frame == "tcp" and cfg.model.cutter_frame == "cutter_tip"
    assert cfg.analytic is not None and cfg.analytic.kind == "schunk-dh"
    assert cfg.analytic.params == {"d1": 0.268, "a2": 0.190, "a3": 0.170, "a4": 0.3623,
                                   "cutter": 0.082}


def test_missing_configuration(tmp_path):
    urdf = tmp_path / "arm.urdf"
    assert load_config(urdf).path is None
    with pytest.raises(ConfigError, match="no configuration beside the URDF"):
        load_config(urdf, required=True)


@pytest.mark.parametrize("text, fragment", [
    ("[model\n", "not valid TOML"),
    ("[tabel]\nz = 0\n", "unknown section(s) [tabel]"),
    ("[model]\ntool = 'tcp'\n", "unknown key(s) tool"),
    ("[model]\ntool_frame = 3\n", "must be a non-empty string"),
    ("[analytic]\nkind = 'puma'\n", "kind = 'puma' is unknown"),
    ("[analytic]\nd1 = 0.2\n", "kind is missing"),
    ("[analytic]\nkind = 'omni-jarillo'\nL1 = 0.1\nL2 = 0.1\nL3 = 0.02\n", "L4 is missing"),
    ("[analytic]\nkind = 'omni-jarillo'\nL1 = -0.1\nL2 = 0.1\nL3 = 0.02\nL4 = 0.1\n",
     "must be a positive finite number"),
    ("[analytic]\nkind = 'omni-jarillo'\nL1 = 'x'\nL2 = 0.1\nL3 = 0.02\nL4 = 0.1\n",
     "must be a number"),
    ("model = 3\n", "[model] must be a table"),
])
def test_bad_configuration_is_one_clear_line(urdf_dir, tmp_path, text, fragment):
    urdf = tmp_path / "arm.urdf"
    shutil.copy(urdf_dir / "schunk_5dof.urdf", urdf)
    config_path_for(urdf).write_text(text)
    with pytest.raises(ConfigError) as info:
        load_config(urdf)
    assert fragment in str(info.value)
    assert "\n" not in str(info.value)
    assert str(config_path_for(urdf)) in str(info.value)
