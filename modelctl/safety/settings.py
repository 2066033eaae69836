"""The safety sections of the configuration beside the URDF.

``[limits]``, ``[table]``, ``[self_collision]`` (with its ``[[self_collision.spheres]]``),
``[guard]`` and ``[damper]``; read and checked by :func:`modelctl.config.load_config`. Names
that refer to the URDF (geometry, links, frames) are checked when the safety layer is built
on a model (:func:`modelctl.safety.guard.SafetyGuard.from_config`), with errors that name
this file.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from pathlib import Path
from typing import Any, Protocol

from modelctl.errors import ConfigError
from modelctl.tomltable import Table as _Table

#: the sections this module reads
SAFETY_SECTIONS = ("limits", "table", "self_collision", "guard", "damper")


class ToolFrames(Protocol):
    """What the table section needs of ``[model]`` (modelctl.config.ModelSection)."""

    tool_frame: str | None
    cutter_frame: str | None


@dataclass(frozen=True)
class LimitsSettings:
    """``[limits]``: host-side joint limits inside the URDF's."""

    #: keep this far (rad or m) inside the URDF position limits
    margin: float = 0.01
    #: fraction of the URDF velocity limit a command may use per cycle
    velocity_scale: float = 1.0


@dataclass(frozen=True)
class TableSettings:
    """``[table]``: the table top (thesis §8.1), in the base frame (m)."""

    height: float = 0.0
    #: nothing may come closer to the table top than this
    margin: float = 0.01
    #: frames whose origin must stay above the table, besides every sphere
    points: tuple[str, ...] = ("tcp",)

    @property
    def z_min(self) -> float:
        return self.height + self.margin


@dataclass(frozen=True)
class SphereSpec:
    """One ``[[self_collision.spheres]]`` entry: how to cover one collision geometry."""

    #: "link/name" of a URDF collision element (cylinder, box or sphere) to cover ...
    geometry: str | None = None
    #: ... or explicit centres (m) in the frame of ``link``
    link: str | None = None
    centres: tuple[tuple[float, float, float], ...] = ()
    #: sphere radius (m); with ``single`` it may be omitted and is then computed
    radius: float | None = None
    #: with explicit centres: one radius per centre instead of ``radius`` (fitted models)
    radii: tuple[float, ...] = ()
    #: one sphere around the whole geometry (the thesis's tool box)
    single: bool = False
    #: name used in messages and codes (default: the geometry name)
    name: str = ""


@dataclass(frozen=True)
class PieceSpec:
    """One ``[[self_collision.pieces]]`` entry: how a mesh element is cut into convex pieces
    for the exact pairs (written by ``modelctl spheres fit``; :mod:`modelctl.safety.convex`)."""

    #: "link/name" of a URDF mesh element
    element: str
    #: its triangles are refined to at most this edge length before the cuts (m)
    edge: float
    #: [piece, nx, ny, nz, offset] in the frame of the element's link: the part of that
    #: piece at n . x >= offset becomes a new piece
    cuts: tuple[tuple[int, float, float, float, float], ...] = ()


@dataclass(frozen=True)
class SelfCollisionSettings:
    """``[self_collision]``: the sphere model of thesis §8.2."""

    #: spheres collide when their centres are closer than r_i + r_j + buffer (m)
    buffer: float = 0.005
    #: every point of a covered geometry lies at least this deep inside a sphere (m)
    clearance: float = 0.002
    #: pairs of links never checked (neighbouring links are never checked)
    ignore: tuple[tuple[str, str], ...] = ()
    spheres: tuple[SphereSpec, ...] = ()
    #: pairs of links checked on their exact collision geometry (coal) instead of their
    #: spheres (:mod:`modelctl.safety.rules.exact_pairs`): pairs the spheres cannot tell
    #: apart because their geometry is always within a few mm
    exact: tuple[tuple[str, str], ...] = ()
    #: an exact pair is in collision closer than this (m); None: the sphere ``buffer``
    exact_buffer: float | None = None
    #: how mesh elements of the exact pairs are cut into convex pieces
    pieces: tuple[PieceSpec, ...] = ()

    @property
    def exact_distance(self) -> float:
        """The safety distance of the exact pairs (m)."""
        return self.buffer if self.exact_buffer is None else self.exact_buffer


@dataclass(frozen=True)
class GuardSettings:
    """``[guard]``: projection of unsafe commands onto the safe set (optional QP layer)."""

    qp: bool = False
    solver: str = "active_set"
    #: weights of ||q - q_cmd||^2_W, one per joint (default: all 1)
    weights: tuple[float, ...] = ()
    #: the QP keeps this much extra margin (m or rad) against linearisation error, but
    #: never more than a row's margin at q_prev (so the QP stays feasible there)
    tighten: float = 0.001
    #: how many of the closest sphere pairs enter the QP each cycle
    pairs_in_qp: int = 8
    #: solver tolerance (absolute and relative)
    tolerance: float = 1e-7


@dataclass(frozen=True)
class DamperSettings:
    """``[damper]``: the velocity damper rule (:mod:`modelctl.safety.rules.damper`)."""

    #: off by default: the guard then behaves as without this section
    enabled: bool = False
    #: γ of ḋ >= −γ (d − d_s), 1/s
    gain: float = 10.0
    #: distances below this (m) are damped
    influence: float = 0.05
    #: d_s: the distance the approach slows toward (m, net of each rule's own margin)
    security: float = 0.0
    #: how many of the nearest distances enter the QP each cycle
    rows: int = 8


@dataclass(frozen=True)
class SafetySettings:
    path: Path | None = None
    limits: LimitsSettings = field(default_factory=LimitsSettings)
    table: TableSettings | None = field(default_factory=TableSettings)
    self_collision: SelfCollisionSettings | None = None
    guard: GuardSettings = field(default_factory=GuardSettings)
    damper: DamperSettings = field(default_factory=DamperSettings)


def _limits(path: Path, data: object) -> LimitsSettings:
    t = _Table(path, "limits", data)
    out = LimitsSettings(margin=t.number_or("margin", 0.01, minimum=0.0),
                         velocity_scale=t.number_or("velocity_scale", 1.0, positive=True))
    t.done()
    return out


def _table(path: Path, data: object, model: ToolFrames) -> TableSettings:
    t = _Table(path, "table", data)
    default_points = tuple(n for n in (model.tool_frame, model.cutter_frame) if n)
    points = t.strings("points") if "points" in t.data else default_points
    out = TableSettings(height=t.number_or("height", 0.0),
                        margin=t.number_or("margin", 0.01, minimum=0.0), points=points)
    t.done()
    return out


def _sphere(path: Path, k: int, data: dict[str, Any]) -> SphereSpec:
    t = _Table(path, f"self_collision.spheres #{k + 1}", data)
    geometry = t.string("geometry")
    link = t.string("link")
    centres_raw = t.data.get("centres")
    t.used.add("centres")
    radius = t.number("radius", positive=True) if "radius" in t.data else None
    t.used.add("radius")
    radii_raw = t.data.get("radii")
    t.used.add("radii")
    single = t.boolean("single", False)
    name = t.string("name") or geometry or link or f"spheres{k + 1}"
    t.done()
    where = f"{path}: [[self_collision.spheres]] #{k + 1}"
    if (geometry is None) == (link is None):
        raise ConfigError(f"{where} needs either geometry = \"link/name\" (a URDF collision "
                          "element to cover) or link = \"...\" with centres = [[x, y, z], ...]")
    centres: tuple[tuple[float, float, float], ...] = ()
    radii: tuple[float, ...] = ()
    if link is not None:
        ok = (isinstance(centres_raw, list) and centres_raw
              and all(isinstance(c, list) and len(c) == 3
                      and all(isinstance(v, int | float) and not isinstance(v, bool) for v in c)
                      for c in centres_raw))
        if not ok:
            raise ConfigError(f"{where}: centres must be a non-empty list of [x, y, z] in m")
        centres = tuple((float(c[0]), float(c[1]), float(c[2])) for c in centres_raw)
        if radii_raw is not None:
            if radius is not None:
                raise ConfigError(f"{where}: give radius = <m> or radii = [...], not both")
            if (not isinstance(radii_raw, list) or len(radii_raw) != len(centres)
                    or not all(isinstance(r, int | float) and not isinstance(r, bool)
                               and r > 0 for r in radii_raw)):
                raise ConfigError(f"{where}: radii must be {len(centres)} positive numbers "
                                  "(m), one per centre")
            radii = tuple(float(r) for r in radii_raw)
        elif radius is None:
            raise ConfigError(f"{where}: explicit centres need radius = <m> (or radii)")
        if single:
            raise ConfigError(f"{where}: single = true goes with geometry, not centres")
    elif centres_raw is not None or radii_raw is not None:
        raise ConfigError(f"{where}: centres and radii go with link, not with geometry")
    if geometry is not None and radius is None and not single:
        raise ConfigError(f"{where}: give radius = <m> (or single = true for one sphere)")
    return SphereSpec(geometry=geometry, link=link, centres=centres, radius=radius,
                      radii=radii, single=single, name=name)


def _link_pairs(path: Path, t: _Table, key: str) -> tuple[tuple[str, str], ...]:
    """``[self_collision] key``: a list of two different link names per entry."""
    t.used.add(key)
    raw = t.data.get(key, [])
    if not isinstance(raw, list) or not all(
            isinstance(p, list) and len(p) == 2 and all(isinstance(n, str) for n in p)
            for p in raw):
        raise ConfigError(f"{path}: [self_collision] {key} must be a list of "
                          "[\"link_a\", \"link_b\"] pairs")
    for a, b in raw:
        if a == b:
            raise ConfigError(f"{path}: [self_collision] {key} pairs link '{a}' with itself; "
                              "name two different links")
    return tuple((a, b) for a, b in raw)


def _piece(path: Path, k: int, data: dict[str, Any]) -> PieceSpec:
    t = _Table(path, f"self_collision.pieces #{k + 1}", data)
    element = t.string("element", required=True)
    edge = t.number("edge", positive=True)
    t.used.add("cuts")
    raw = t.data.get("cuts", [])
    t.done()
    where = f"{path}: [[self_collision.pieces]] #{k + 1} ({element}) cuts"
    ok = isinstance(raw, list) and all(
        isinstance(c, list) and len(c) == 5
        and all(isinstance(v, int | float) and not isinstance(v, bool) for v in c)
        and isinstance(c[0], int) and 0 <= c[0] <= i and any(c[1:4])
        for i, c in enumerate(raw))
    if not ok:
        raise ConfigError(f"{where} must be a list of [piece, nx, ny, nz, offset] with piece "
                          "an existing piece number (0 .. cuts so far) and n not zero; "
                          "re-run modelctl spheres fit to write them")
    assert element is not None
    return PieceSpec(element=element, edge=edge,
                     cuts=tuple((int(c[0]), float(c[1]), float(c[2]), float(c[3]),
                                 float(c[4])) for c in raw))


def _self_collision(path: Path, data: object) -> SelfCollisionSettings:
    t = _Table(path, "self_collision", data)
    buffer = t.number_or("buffer", 0.005, minimum=0.0)
    clearance = t.number_or("clearance", 0.002, minimum=0.0)
    ignore = _link_pairs(path, t, "ignore")
    exact = _link_pairs(path, t, "exact")
    exact_buffer = (t.number_or("exact_buffer", buffer, minimum=0.0)
                    if "exact_buffer" in t.data else None)
    specs = tuple(_sphere(path, k, d) for k, d in enumerate(t.tables("spheres")))
    pieces = tuple(_piece(path, k, d) for k, d in enumerate(t.tables("pieces")))
    t.done()
    if not specs:
        raise ConfigError(f"{path}: [self_collision] has no [[self_collision.spheres]]; "
                          "declare the sphere model or remove the section")
    ignored = {frozenset(p) for p in ignore}
    for a, b in exact:
        if frozenset((a, b)) in ignored:
            raise ConfigError(f"{path}: [self_collision] lists [\"{a}\", \"{b}\"] in both "
                              "ignore and exact; keep it in exact (checked on its geometry) "
                              "or in ignore (never checked), not both")
    return SelfCollisionSettings(buffer=buffer, clearance=clearance, ignore=ignore,
                                 spheres=specs, exact=exact, exact_buffer=exact_buffer,
                                 pieces=pieces)


def _guard(path: Path, data: object) -> GuardSettings:
    t = _Table(path, "guard", data)
    qp = t.boolean("qp", False)
    solver = t.string("solver", "active_set") or "active_set"
    t.used.add("weights")
    weights_raw = t.data.get("weights", [])
    if not isinstance(weights_raw, list) or not all(
            isinstance(w, int | float) and not isinstance(w, bool) and w > 0
            for w in weights_raw):
        raise ConfigError(f"{path}: [guard] weights must be a list of positive numbers, "
                          "one per joint")
    out = GuardSettings(qp=qp, solver=solver, weights=tuple(float(w) for w in weights_raw),
                        tighten=t.number_or("tighten", 0.001, minimum=0.0),
                        pairs_in_qp=t.integer_or("pairs_in_qp", 8, minimum=1),
                        tolerance=t.number_or("tolerance", 1e-7, positive=True))
    t.done()
    return out


def _damper(path: Path, data: object) -> DamperSettings:
    t = _Table(path, "damper", data)
    out = DamperSettings(enabled=t.boolean("enabled", False),
                         gain=t.number_or("gain", 10.0, positive=True),
                         influence=t.number_or("influence", 0.05, positive=True),
                         security=t.number_or("security", 0.0, minimum=0.0),
                         rows=t.integer_or("rows", 8, minimum=1))
    t.done()
    if not out.security < out.influence:
        raise ConfigError(f"{path}: [damper] security = {out.security} must be less than "
                          f"influence = {out.influence} (m): the damper acts between them")
    return out


def read_safety(path: Path, raw: dict[str, Any], model: ToolFrames) -> SafetySettings:
    """The safety sections of one parsed configuration file (defaults where absent)."""
    return SafetySettings(
        path=path,
        limits=_limits(path, raw.get("limits", {})),
        table=_table(path, raw.get("table", {}), model),
        self_collision=(_self_collision(path, raw["self_collision"])
                        if "self_collision" in raw else None),
        guard=_guard(path, raw.get("guard", {})),
        damper=_damper(path, raw.get("damper", {})),
    )
