"""The strategy registry: built-ins, a plugin installed by a test package, errors.

A plugin "distribution" is a ``*.dist-info`` folder (METADATA + entry_points.txt) and a
module on a temporary ``sys.path`` entry: exactly what ``pip install`` leaves behind, found
by ``importlib.metadata`` the same way.
"""

from __future__ import annotations

import textwrap
from importlib.metadata import entry_points

import numpy as np
import pytest

from modelctl.errors import ConfigError
from strategies import registry

PLUGIN = '''
"""A test strategy: the arm holds where it was engaged, plus a configurable offset."""
import numpy as np


class Hold:
    name = "{name}"

    def __init__(self, offset):
        self.offset, self.q = offset, None

    def engage(self, master, slave):
        self.q = slave.q_sent + self.offset

    def command(self, master, slave, dt):
        return self.q


def make(model, params, where):
    """Hold still (a test plugin)."""
    extra = set(params) - {{"offset"}}
    if extra:
        from modelctl.errors import ConfigError
        raise ConfigError(f"{{where}}: [strategy.{name}] has unknown key(s) {{sorted(extra)}}")
    if params.get("offset") == "boom":
        raise RuntimeError("the factory broke\\nsecond line")
    return Hold(float(params.get("offset", 0.0)))


def not_a_strategy(model, params, where):
    """Returns the wrong thing."""
    return 42
'''


def install_plugin(tmp_path, monkeypatch, dist="tinyplug", name="hold",
                   target="tinyplug_strategy:make", source=PLUGIN, extra=""):
    """Write a dist-info + module into ``tmp_path`` and put it on sys.path."""
    info = tmp_path / f"{dist}-0.3.dist-info"
    info.mkdir()
    (info / "METADATA").write_text(f"Metadata-Version: 2.1\nName: {dist}\nVersion: 0.3\n")
    (info / "entry_points.txt").write_text(
        f"[modelctl.strategies]\n{name} = {target}\n{extra}")
    module = target.split(":")[0]
    if source is not None:
        (tmp_path / f"{module}.py").write_text(textwrap.dedent(source.format(name=name)))
    monkeypatch.syspath_prepend(str(tmp_path))
    return tmp_path


def test_the_built_ins_are_registered():
    found = registry.available()
    assert found["ppc"] == "strategies.ppc:create"
    assert found["bpsc"] == "strategies.bpsc:create"
    assert found["hybrid"] == "strategies.hybrid:create"
    assert found["cartesian"] == "strategies.cartesian:create"
    infos = {i.name: i for i in registry.info()}
    assert infos["ppc"].description.startswith("Position-position (eq. 6.2-6.3)")
    assert infos["ppc"].package.startswith("modelctl ")


def test_a_plugin_of_another_package_is_found_and_built(arm, tmp_path, monkeypatch,
                                                         make_master, make_slave):
    install_plugin(tmp_path, monkeypatch)
    assert any(ep.name == "hold" for ep in entry_points(group=registry.GROUP))
    assert registry.available()["hold"] == "tinyplug_strategy:make"
    info = {i.name: i for i in registry.info()}["hold"]
    assert info.package == "tinyplug 0.3" and info.description == "Hold still (a test plugin)."
    s = registry.create("hold", arm, {"offset": 0.1}, "x.teleop.toml")
    sl = make_slave(arm, np.zeros(5))
    s.engage(make_master([0, 0, 0, 0]), sl)
    assert s.command(make_master([1, 1, 1, 1]), sl, 0.01).tolist() == [0.1] * 5


def test_unknown_name_lists_the_installed_ones(arm):
    with pytest.raises(ConfigError) as exc:
        registry.create("joystick", arm, {}, "x.toml")
    msg = str(exc.value)
    assert "unknown strategy 'joystick'; installed: bpsc, cartesian, hybrid, ppc" in msg
    assert "\n" not in msg


def test_a_plugin_that_does_not_import(arm, tmp_path, monkeypatch):
    install_plugin(tmp_path, monkeypatch, dist="brokenplug", name="broken",
                   target="brokenplug_mod:make", source="import no_such_module_xyz\n")
    with pytest.raises(ConfigError) as exc:
        registry.create("broken", arm, {}, "x.toml")
    msg = str(exc.value)
    assert "strategy plugin 'broken' (brokenplug_mod:make, from brokenplug 0.3)" in msg
    assert "ModuleNotFoundError" in msg and "\n" not in msg
    listed = {i.name: i for i in registry.info()}["broken"]
    assert listed.error and not listed.description


def test_a_factory_that_raises(arm, tmp_path, monkeypatch):
    install_plugin(tmp_path, monkeypatch)
    with pytest.raises(ConfigError) as exc:
        registry.create("hold", arm, {"offset": "boom"}, "x.toml")
    msg = str(exc.value)
    assert msg == ("strategy plugin 'hold' (tinyplug_strategy:make, from tinyplug 0.3) failed "
                   "to build: RuntimeError: the factory broke")


def test_a_bad_parameter_keeps_the_plugins_own_message(arm, tmp_path, monkeypatch):
    install_plugin(tmp_path, monkeypatch)
    with pytest.raises(ConfigError, match=r"^x.toml: \[strategy.hold\] has unknown key"):
        registry.create("hold", arm, {"speed": 1}, "x.toml")


def test_a_factory_returning_no_strategy(arm, tmp_path, monkeypatch):
    install_plugin(tmp_path, monkeypatch, name="wrong", target="tinyplug_strategy:not_a_strategy")
    with pytest.raises(ConfigError, match="returned a int, not a Strategy"):
        registry.create("wrong", arm, {}, "x.toml")


def test_a_name_registered_twice(arm, tmp_path, monkeypatch):
    a, b = tmp_path / "a", tmp_path / "b"
    a.mkdir()
    b.mkdir()
    install_plugin(a, monkeypatch, dist="plugone", name="twin", target="twin_one:make")
    install_plugin(b, monkeypatch, dist="plugtwo", name="twin", target="twin_two:make")
    with pytest.raises(ConfigError, match="registered by more than one package"):
        registry.create("twin", arm, {}, "x.toml")
