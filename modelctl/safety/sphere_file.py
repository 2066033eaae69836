"""Write a fitted sphere model into the configuration beside the URDF, atomically.

The ``[self_collision]`` section (with its ``[[self_collision.spheres]]`` entries) of the
``.toml`` is replaced by the fitted one, everything else is kept as written; a missing
file is created with a ``[model]`` and a ``[table]`` the user must check. The text goes to
a temporary file in the same folder, which is then renamed over the old one, so a reader
never sees half a file and a failure leaves the old file untouched.
"""

from __future__ import annotations

import os
import re
import tempfile
from collections.abc import Mapping, Sequence
from pathlib import Path

import numpy as np

from modelctl.model import RobotModel
from modelctl.safety.acm import PairEvidence
from modelctl.safety.convex import ElementPieces
from modelctl.safety.fitting import FittedElement, link_centres

_HEADER = re.compile(r"^\s*\[\[?\s*([A-Za-z0-9_.\-]+)\s*\]\]?")


def _num(v: float) -> str:
    text = f"{v:.5f}".rstrip("0").rstrip(".")
    return "0.0" if text in ("0", "-0") else text


def link_frame_cuts(model: RobotModel, pieces: ElementPieces) -> list[list[float]]:
    """The cuts of a mesh's pieces (joint frame) in the frame of the element's link."""
    link = pieces.name.split("/", 1)[0]
    frame = model.pin.frames[model.pin.getFrameId(link)]
    R, t = np.array(frame.placement.rotation), np.array(frame.placement.translation)
    if int(frame.parentJoint) != pieces.joint:
        R, t = np.eye(3), np.zeros(3)
    out = []
    for g, nx, ny, nz, o in pieces.cuts:
        n = np.array([nx, ny, nz])
        out.append([int(g), *(float(v) for v in R.T @ n), float(o - n @ t)])
    return out


def self_collision_text(model: RobotModel, fitted: Sequence[FittedElement],
                        evidence: Sequence[PairEvidence], clearance: float, buffer: float,
                        note: str, exact_buffer: float | None = None,
                        pieces: Mapping[str, ElementPieces] | None = None,
                        exact_detail: Mapping[tuple[str, str], Mapping[str, float]] | None = None
                        ) -> str:
    """The ``[self_collision]`` section of a fitted model, centres in each link's frame."""
    lines = ["# The sphere model, fitted by `modelctl spheres fit` " + note + ".",
             "# Each entry covers one collision element of the URDF; centres are in the frame",
             "# of `link` (m), one radius per centre. Edit freely, then run",
             "# `modelctl verify-spheres` to certify the result again.",
             "[self_collision]",
             f"buffer = {_num(buffer)}           # m: spheres collide closer than r_i + r_j "
             "+ buffer",
             f"clearance = {_num(clearance)}        # m: every point of the geometry lies this "
             "deep inside",
             f"# link pairs checked on {evidence[0].samples if evidence else 0} random "
             "configurations with coal on the exact geometry",
             "# (adjacent pairs are never checked; 'never' pairs may be uncommented to save "
             "checks):",
             "ignore = ["]
    for e in evidence:
        what = f"in collision in {e.collisions} of {e.samples} samples"
        if e.kind == "always":
            lines.append(f'    ["{e.a}", "{e.b}"],   # always: {what}')
        elif e.kind == "never":
            lines.append(f'    # ["{e.a}", "{e.b}"],   # never: {what}')
        elif e.kind == "adjacent":
            lines.append(f"    # {e.a} - {e.b}: adjacent, never checked")
    lines.append("]")
    exact = [e for e in evidence if e.kind == "exact"]
    lines += ["# link pairs the spheres serve badly (their spheres overlap in many samples where",
              "# the geometry is apart): checked on convex pieces of their geometry instead",
              "exact = ["]
    for e in exact:
        cost = (exact_detail or {}).get((e.a, e.b), {}).get("gjk_iterations_per_check")
        lines.append(f'    ["{e.a}", "{e.b}"],   # geometry in collision in {e.collisions} of '
                     f"{e.samples} samples"
                     + (f"; {cost:.2f} GJK iterations per check" if cost is not None else ""))
    lines.append("]")
    if exact_buffer is not None:
        lines.append(f"exact_buffer = {_num(exact_buffer)}   # m: an exact pair is in collision "
                     "closer than this")
    for name, p in sorted((pieces or {}).items()):
        if not p.cuts:                  # convex, or one hull: nothing to store
            continue
        cuts = link_frame_cuts(model, p)
        lines += ["", "# the convex pieces of a mesh of an exact pair: its triangles, refined to "
                  "`edge`, cut in turn", "# by planes [piece, nx, ny, nz, offset] (the part of "
                  "that piece at n . x >= offset becomes", f"# a new piece; link frame); "
                  f"{len(p.pieces)} pieces; full precision, so the guard rebuilds the same ones",
                  "[[self_collision.pieces]]", f'element = "{name}"', f"edge = {p.edge!r}",
                  "cuts = [" + ", ".join("[" + ", ".join([str(c[0])] + [repr(v) for v in c[1:]])
                                         + "]" for c in cuts) + "]"]
    for f in fitted:
        local = link_centres(model, f)
        lines += ["", "[[self_collision.spheres]]",
                  f'name = "{f.name}"   # {f.kind}, {len(f.radii)} sphere(s)',
                  f'link = "{f.link}"',
                  "centres = [" + ", ".join("[" + ", ".join(_num(v) for v in c) + "]"
                                            for c in local) + "]",
                  "radii = [" + ", ".join(_num(r) for r in f.radii) + "]"]
    return "\n".join(lines) + "\n"


def default_sections(model: RobotModel, table_height: float) -> str:
    """``[model]`` and ``[table]`` for a URDF that had no configuration."""
    return (f"# Configuration of {model.urdf.path.name}, written by `modelctl spheres fit`.\n"
            "# CHECK every value marked CHECK before running the guard on the arm.\n\n"
            "[model]\n"
            f'tool_frame = "{model.end_link()}"   # CHECK: the last link of the chain\n\n'
            "# The table top in the base frame (m). CHECK: measured nothing; put it where the\n"
            "# table is. The default is 0 (the base origin) or just below the lowest sphere\n"
            "# of the first moving link, whichever is lower.\n"
            "[table]\n"
            f"height = {_num(table_height)}\n"
            "margin = 0.01\n\n")


def replace_self_collision(text: str, section: str) -> str:
    """``text`` with its self_collision section(s) replaced by ``section`` (or appended)."""
    out: list[str] = []
    inserted = False
    skipping = False
    pending: list[str] = []      # comment lines right before a header
    for line in text.splitlines(keepends=True):
        m = _HEADER.match(line)
        if m:
            name = m.group(1)
            if name == "self_collision" or name.startswith("self_collision."):
                if not inserted:
                    out.append(section)
                    inserted = True
                pending = []
                skipping = True
                continue
            skipping = False
            out.extend(pending)
            pending = []
            out.append(line)
            continue
        if skipping:           # comments before the next section belong to it
            pending = [*pending, line] if line.lstrip().startswith("#") else []
            continue
        if line.lstrip().startswith("#"):
            pending.append(line)
        else:
            out.extend(pending)
            pending = []
            out.append(line)
    if not inserted:
        if out and not out[-1].endswith("\n"):
            out.append("\n")
        out.append("\n" + section)
        out.extend(pending)
    else:
        out.extend(pending)
    return "".join(out)


def write_atomically(path: Path, text: str) -> None:
    """Write ``text`` to ``path`` via a temporary file in the same folder and a rename."""
    fd, tmp = tempfile.mkstemp(prefix=f".{path.name}.", suffix=".tmp", dir=path.parent)
    try:
        with os.fdopen(fd, "w") as fh:
            fh.write(text)
        os.replace(tmp, path)
    except BaseException:
        Path(tmp).unlink(missing_ok=True)
        raise
