"""``modelctl strategies``: what is installed, including a plugin of another package."""

from __future__ import annotations

import json
import subprocess
import sys

from modelctl.cli import main
from tests.strategies.test_registry import install_plugin


def test_lists_the_built_ins(capsys):
    assert main(["strategies"]) == 0
    out = capsys.readouterr().out
    for name in ("ppc", "bpsc", "hybrid"):
        assert f"strategies.{name}:create" in out
    assert "Position-position (eq. 6.2-6.3)" in out


def test_json_lists_a_plugin_of_a_test_package(tmp_path, monkeypatch, capsys):
    install_plugin(tmp_path, monkeypatch)
    assert main(["strategies", "--json"]) == 0
    out = json.loads(capsys.readouterr().out)
    assert out["group"] == "modelctl.strategies"
    names = {s["name"]: s for s in out["strategies"]}
    assert {"ppc", "bpsc", "hybrid", "hold"} <= set(names)
    assert names["hold"] == {"name": "hold", "target": "tinyplug_strategy:make",
                             "package": "tinyplug 0.3",
                             "description": "Hold still (a test plugin).", "error": ""}


def test_a_broken_plugin_is_listed_with_the_reason_and_exit_1(tmp_path, monkeypatch, capsys):
    install_plugin(tmp_path, monkeypatch, dist="brokenplug", name="broken",
                   target="brokenplug_mod:make", source="raise ImportError('no gpu')\n")
    assert main(["strategies"]) == 1
    out = capsys.readouterr().out
    assert "CANNOT LOAD: strategy plugin 'broken'" in out and "no gpu" in out


def test_the_installed_command():
    r = subprocess.run([sys.executable, "-m", "modelctl", "strategies", "--json"],
                       capture_output=True, text=True, check=False)
    assert r.returncode == 0, r.stderr
    assert {s["name"] for s in json.loads(r.stdout)["strategies"]} >= {"ppc", "bpsc", "hybrid"}


def test_bad_option_is_one_line_exit_2():
    r = subprocess.run([sys.executable, "-m", "modelctl", "strategies", "--jsn"],
                       capture_output=True, text=True, check=False)
    assert r.returncode == 2 and len(r.stderr.strip().splitlines()) == 1
