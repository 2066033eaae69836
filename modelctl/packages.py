"""Where a URDF's meshes are: ``package://`` and relative paths resolved to files.

ROS-style URDFs name meshes ``package://PKG/path/to/mesh.stl``; the folder that holds the
package ``PKG`` comes, in this order, from ``--package-dir DIR`` (repeatable), the
``ROS_PACKAGE_PATH`` (ROS 1) and ``AMENT_PREFIX_PATH`` (ROS 2: ``PREFIX/share``)
variables, and the URDF's own folder and its parents (a description package usually holds
its URDF a few folders below the package root). A directory counts when it holds ``PKG``
as a sub-folder or is itself called ``PKG``. Plain relative paths are relative to the
URDF's folder, as urdfdom reads them; ``file://`` paths are taken as written.
"""

from __future__ import annotations

import os
from collections.abc import Sequence
from pathlib import Path

from modelctl.errors import URDFError

PACKAGE = "package://"
FILE = "file://"


def search_dirs(urdf: Path, package_dirs: Sequence[str | Path] = ()) -> tuple[Path, ...]:
    """Candidate package folders, first match wins (see the module docstring)."""
    out: list[Path] = [Path(d) for d in package_dirs]
    for entry in os.environ.get("ROS_PACKAGE_PATH", "").split(os.pathsep):
        if entry:
            out.append(Path(entry))
    for entry in os.environ.get("AMENT_PREFIX_PATH", "").split(os.pathsep):
        if entry:
            out.append(Path(entry) / "share")
    here = urdf.resolve().parent
    out.extend([here, *here.parents])
    seen: set[Path] = set()
    unique = []
    for d in out:
        if d not in seen:
            seen.add(d)
            unique.append(d)
    return tuple(unique)


def resolve_mesh(filename: str, urdf: Path, dirs: Sequence[Path], link: str,
                 explicit: Sequence[str | Path] = ()) -> tuple[Path, Path | None]:
    """(mesh file, the package folder's parent that resolved it or None) for ``filename``.

    Raises :class:`URDFError` naming the mesh, the link, where it was looked for and the
    option that fixes it.
    """
    if filename.startswith(PACKAGE):
        rest = filename[len(PACKAGE):]
        package, _, inner = rest.partition("/")
        for d in dirs:
            if (d / package / inner).is_file():
                return d / package / inner, d
            if d.name == package and (d / inner).is_file():
                return d / inner, d.parent
        given = ", ".join(str(d) for d in explicit) or "none"
        raise URDFError(
            f"{urdf}: the collision mesh '{filename}' of link '{link}' is not found: no "
            f"package folder '{package}' holding '{inner}' in --package-dir ({given}), "
            "ROS_PACKAGE_PATH, AMENT_PREFIX_PATH or above the URDF; pass --package-dir DIR "
            f"with the folder that contains '{package}/'")
    path = Path(filename[len(FILE):]) if filename.startswith(FILE) else Path(filename)
    if not path.is_absolute():
        path = urdf.resolve().parent / path
    if not path.is_file():
        raise URDFError(f"{urdf}: the collision mesh '{filename}' of link '{link}' is not found "
                        f"(looked at {path}); fix the filename in the URDF (relative paths "
                        "start at the URDF's folder)")
    return path, None
