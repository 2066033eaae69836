"""Writing a fitted [self_collision] keeps the rest of the .toml and is atomic."""

from __future__ import annotations

import tomllib
from pathlib import Path

import pytest

from modelctl.safety.sphere_file import replace_self_collision, write_atomically

OLD = """# Configuration
[model]
tool_frame = "tcp"

# the old sphere model
[self_collision]
buffer = 0.005

[[self_collision.spheres]]
geometry = "a/b"
radius = 0.1

# What the guard does
[guard]
qp = true
"""

NEW = "[self_collision]\nbuffer = 0.004\n\n[[self_collision.spheres]]\nlink = \"a\"\n" \
      "centres = [[0.0, 0.0, 0.0]]\nradii = [0.1]\n"


def test_replace_keeps_other_sections_and_their_comments():
    text = replace_self_collision(OLD, NEW)
    data = tomllib.loads(text)
    assert data["model"] == {"tool_frame": "tcp"} and data["guard"] == {"qp": True}
    assert data["self_collision"]["buffer"] == 0.004
    assert data["self_collision"]["spheres"] == [{"link": "a", "centres": [[0.0, 0.0, 0.0]],
                                                  "radii": [0.1]}]
    assert "# What the guard does" in text and "the old sphere model" not in text
    assert text.count("[self_collision]") == 1


def test_replace_appends_when_missing():
    text = replace_self_collision('[model]\ntool_frame = "tcp"\n', NEW)
    assert tomllib.loads(text)["self_collision"]["buffer"] == 0.004


def test_write_is_atomic(tmp_path, monkeypatch):
    path = tmp_path / "arm.toml"
    path.write_text("old\n")
    write_atomically(path, "new\n")
    assert path.read_text() == "new\n"

    def broken(src, dst):
        raise OSError("disk full")

    monkeypatch.setattr("os.replace", broken)
    with pytest.raises(OSError):
        write_atomically(path, "newer\n")
    assert path.read_text() == "new\n"                 # untouched
    assert sorted(p.name for p in tmp_path.iterdir()) == ["arm.toml"]   # no temp file left


def test_exact_pairs_are_written_with_their_evidence(arm):
    from modelctl.safety.acm import PairEvidence
    from modelctl.safety.settings import _self_collision
    from modelctl.safety.sphere_file import self_collision_text
    evidence = [PairEvidence("base_link", "link3", "exact", 12, 300),
                PairEvidence("base_link", "link4", "never", 0, 300),
                PairEvidence("link1", "link3", "always", 300, 300)]
    text = self_collision_text(arm, [], evidence, 0.002, 0.005, "(test)")
    assert '["base_link", "link3"],   # geometry in collision in 12 of 300 samples' in text
    data = tomllib.loads(text)["self_collision"]
    assert data["exact"] == [["base_link", "link3"]] and data["ignore"] == [["link1", "link3"]]
    entry = {"link": "a", "centres": [[0, 0, 0]], "radii": [0.1]}
    sc = _self_collision(Path("arm.toml"), {**data, "spheres": [entry]})
    assert sc.exact == (("base_link", "link3"),) and sc.ignore == (("link1", "link3"),)
