"""URDF checking: every malformed file is one clear error line."""

from __future__ import annotations

import pytest

from modelctl.errors import URDFError
from modelctl.urdf import read_urdf

LIMIT = '<limit lower="-1" upper="1" velocity="1" effort="1"/>'


def robot(body: str) -> str:
    return f'<?xml version="1.0"?><robot name="r"><link name="a"/><link name="b"/>{body}</robot>'


def joint(jtype: str = "revolute", parent: str = "a", child: str = "b", extra: str = LIMIT,
          name: str = "j") -> str:
    return (f'<joint name="{name}" type="{jtype}"><parent link="{parent}"/>'
            f'<child link="{child}"/>{extra}</joint>')


BAD = {
    "not well-formed XML": "<robot name='r'><link name='a'></robot>",
    "not <robot>": "<model name='r'/>",
    "has no name attribute": "<robot><link name='a'/></robot>",
    "contains no <link>": "<robot name='r'/>",
    "is defined twice": robot('<link name="a"/>' + joint()),
    "has type 'floating'": robot(joint("floating", extra="")),
    "which is not a movable joint": robot(joint(extra=LIMIT + '<mimic joint="x"/>')),
    "has no <child": robot('<joint name="j" type="fixed"><parent link="a"/></joint>'),
    "which is not defined": robot(joint(child="c")),
    "has no <limit>": robot(joint(extra="")),
    "has no velocity": robot(joint(extra='<limit lower="-1" upper="1" effort="1"/>')),
    "not a number": robot(joint(extra='<limit lower="x" upper="1" velocity="1" effort="1"/>')),
    "lower=1.0 >= upper=-1.0": robot(joint(
        extra='<limit lower="1" upper="-1" velocity="1" effort="1"/>')),
    "root links": robot(""),
    "is the child of two joints": robot(joint() + joint(name="k")),
    "has no movable joint": robot(joint("fixed", extra="")),
    "form a loop": ('<robot name="r"><link name="a"/><link name="b"/><link name="c"/>'
                    + joint("fixed", "a", "b", "") + joint("fixed", "b", "a", "", name="k")
                    + "</robot>"),
}


@pytest.mark.parametrize("fragment", list(BAD))
def test_bad_urdf_is_one_clear_line(tmp_path, fragment):
    path = tmp_path / "bad.urdf"
    path.write_text(BAD[fragment])
    with pytest.raises(URDFError) as info:
        read_urdf(path)
    message = str(info.value)
    assert fragment in message
    assert "\n" not in message
    assert str(path) in message


def test_missing_and_directory_paths(tmp_path):
    with pytest.raises(URDFError, match="no such file"):
        read_urdf(tmp_path / "none.urdf")
    with pytest.raises(URDFError, match="is not a file"):
        read_urdf(tmp_path)


def test_collision_names_are_kept(arm):
    names = arm.urdf.collision_names
    assert names["link5"] == ("fts", "gripper_body", "fingers", "cutter")
    assert arm.urdf.root_link == "base_link"
    assert [j.name for j in arm.urdf.movable_joints] == [f"joint{i}" for i in range(1, 6)]
