"""Read and check a URDF file before it reaches Pinocchio.

Pinocchio's parser (urdfdom) reports problems through console messages and a generic
exception. This module checks the file first, with Python's XML parser, and turns every
problem into one :class:`~modelctl.errors.URDFError` line that names the file, the element
and the fix. It also keeps what Pinocchio drops: the ``name`` of each ``<collision>``.
"""

from __future__ import annotations

import math
import xml.etree.ElementTree as ET
from dataclasses import dataclass
from pathlib import Path

from modelctl.errors import URDFError

#: URDF joint types a serial arm may use. Fixed joints become frames.
SUPPORTED_JOINT_TYPES = frozenset({"revolute", "continuous", "prismatic", "fixed"})


@dataclass(frozen=True)
class JointInfo:
    """One ``<joint>`` as written in the file."""

    name: str
    type: str
    parent: str
    child: str
    #: for a mimic joint: (leader joint, multiplier, offset): q = multiplier q_leader + offset
    mimic: tuple[str, float, float] | None = None


@dataclass(frozen=True)
class URDFInfo:
    """What :func:`read_urdf` learned about a file (names only; numbers come from Pinocchio)."""

    path: Path
    robot_name: str
    links: tuple[str, ...]
    joints: tuple[JointInfo, ...]
    root_link: str
    #: collision element names per link, in file order ("" where the element has no name)
    collision_names: dict[str, tuple[str, ...]]
    #: (link, filename as written) of every collision <mesh>, in file order
    collision_meshes: tuple[tuple[str, str], ...] = ()

    @property
    def movable_joints(self) -> tuple[JointInfo, ...]:
        return tuple(j for j in self.joints if j.type != "fixed")


def _fail(path: Path, what: str, fix: str) -> URDFError:
    return URDFError(f"{path}: {what}; {fix}")


def _float_attr(path: Path, elem: ET.Element, attr: str, where: str) -> float | None:
    text = elem.get(attr)
    if text is None:
        return None
    try:
        value = float(text)
    except ValueError:
        raise _fail(path, f"{where} has {attr}='{text}', not a number",
                    "write a decimal number in SI units") from None
    if not math.isfinite(value):
        raise _fail(path, f"{where} has {attr}='{text}'", "use a finite number")
    return value


def read_urdf(path: str | Path) -> URDFInfo:
    """Check that ``path`` is a well-formed URDF of a tree of supported joints.

    Raises :class:`URDFError` (one line) for a missing file, broken XML, a missing name,
    parent or child, an unknown link, an unsupported joint type (floating, planar),
    a movable joint without limits or with an empty range, several roots, a loop, or a
    mimic joint that follows no movable joint.
    """
    path = Path(path)
    if not path.exists():
        raise URDFError(f"{path}: no such file; pass --urdf with the path of a URDF file")
    if not path.is_file():
        raise URDFError(f"{path}: is not a file; pass --urdf with the path of a URDF file")
    try:
        root = ET.parse(path).getroot()
    except ET.ParseError as exc:
        raise _fail(path, f"not well-formed XML ({exc})", "fix the XML at that line") from None
    except OSError as exc:
        raise URDFError(f"{path}: cannot be read ({exc.strerror}); check the permissions") from None
    if root.tag != "robot":
        raise _fail(path, f"the root element is <{root.tag}>, not <robot>",
                    "a URDF file starts with <robot name=...>")
    robot_name = root.get("name") or ""
    if not robot_name:
        raise _fail(path, "<robot> has no name attribute", "add name=\"...\"")

    links: list[str] = []
    meshes: list[tuple[str, str]] = []
    collision_names: dict[str, tuple[str, ...]] = {}
    for elem in root.findall("link"):
        name = elem.get("name")
        if not name:
            raise _fail(path, "a <link> has no name attribute", "name every link")
        if name in collision_names:
            raise _fail(path, f"link '{name}' is defined twice", "give each link its own name")
        links.append(name)
        collision_names[name] = tuple(c.get("name", "") for c in elem.findall("collision"))
        for c in elem.findall("collision"):
            mesh = c.find("geometry/mesh")
            if mesh is not None:
                if not mesh.get("filename"):
                    raise _fail(path, f"a collision <mesh> of link '{name}' has no filename",
                                "add filename=\"package://...\" or a path")
                meshes.append((name, mesh.get("filename", "")))
    if not links:
        raise _fail(path, "contains no <link>", "describe the robot's links and joints")

    joints: list[JointInfo] = []
    parent_of: dict[str, str] = {}
    seen: set[str] = set()
    for elem in root.findall("joint"):
        name = elem.get("name")
        if not name:
            raise _fail(path, "a <joint> has no name attribute", "name every joint")
        if name in seen:
            raise _fail(path, f"joint '{name}' is defined twice", "give each joint its own name")
        seen.add(name)
        jtype = elem.get("type", "")
        if jtype not in SUPPORTED_JOINT_TYPES:
            raise _fail(path, f"joint '{name}' has type '{jtype}'",
                        "modelctl models serial arms with revolute, continuous, prismatic "
                        "and fixed joints")
        mimic = None
        mimic_elem = elem.find("mimic")
        if mimic_elem is not None:
            leader = mimic_elem.get("joint")
            if not leader:
                raise _fail(path, f"the <mimic> of joint '{name}' names no joint",
                            "add joint=\"<the joint it follows>\"")
            where = f"the <mimic> of joint '{name}'"
            mult = _float_attr(path, mimic_elem, "multiplier", where)
            offset = _float_attr(path, mimic_elem, "offset", where)
            mimic = (leader, 1.0 if mult is None else mult, offset or 0.0)
        ends = {}
        for tag in ("parent", "child"):
            sub = elem.find(tag)
            link = sub.get("link") if sub is not None else None
            if not link:
                raise _fail(path, f"joint '{name}' has no <{tag} link=...>",
                            f"add the {tag} link of the joint")
            if link not in collision_names:
                raise _fail(path, f"joint '{name}' names {tag} link '{link}', which is not "
                            "defined", "define the link or correct the name")
            ends[tag] = link
        if ends["child"] in parent_of:
            raise _fail(path, f"link '{ends['child']}' is the child of two joints",
                        "a URDF describes a tree: each link has one parent joint")
        parent_of[ends["child"]] = ends["parent"]
        if jtype in ("revolute", "prismatic"):
            limit = elem.find("limit")
            if limit is None:
                raise _fail(path, f"{jtype} joint '{name}' has no <limit>",
                            "add <limit lower=... upper=... velocity=... effort=...>")
            where = f"the <limit> of joint '{name}'"
            values = {a: _float_attr(path, limit, a, where)
                      for a in ("lower", "upper", "velocity", "effort")}
            for attr in ("velocity", "effort"):
                if values[attr] is None:
                    raise _fail(path, f"{where} has no {attr}", f"add {attr}=... (SI units)")
            lower = values["lower"] or 0.0
            upper = values["upper"] or 0.0
            if not lower < upper:
                raise _fail(path, f"{where} has lower={lower} >= upper={upper}",
                            "give the joint a non-empty range (lower < upper, in rad or m)")
        joints.append(JointInfo(name, jtype, ends["parent"], ends["child"], mimic))

    roots = [link for link in links if link not in parent_of]
    if len(roots) != 1:
        raise _fail(path, f"has {len(roots)} root links ({', '.join(roots) or 'none'})",
                    "connect every link to one base link through joints")
    for start in links:  # a loop would leave a link whose ancestry never reaches the root
        link, steps = start, 0
        while link in parent_of:
            link, steps = parent_of[link], steps + 1
            if steps > len(links):
                raise _fail(path, f"the joints form a loop through link '{start}'",
                            "a URDF describes a tree without loops")
    types = {j.name: j.type for j in joints}
    for j in joints:
        if j.mimic is not None and types.get(j.mimic[0], "fixed") == "fixed":
            raise _fail(path, f"joint '{j.name}' mimics '{j.mimic[0]}', which is not a movable "
                        "joint of the file", "name a revolute, continuous or prismatic joint")
    if not any(j.type != "fixed" for j in joints):
        raise _fail(path, "has no movable joint", "a robot model needs at least one joint")
    return URDFInfo(path, robot_name, tuple(links), tuple(joints), roots[0], collision_names,
                    tuple(meshes))
