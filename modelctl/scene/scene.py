"""The task scene: the stations of thesis §9.1 in the arm's base frame, read from the scene
file beside the URDF (``robot.scene.toml``), validated at load with one-line errors.

The scene is built once and immutable (like the model); the progress of a session (wires
cut, stations lost) lives in :class:`modelctl.scene.task.TaskState`.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from pathlib import Path
from typing import Any

from modelctl.errors import ConfigError
from modelctl.scene.obstacle import Box
from modelctl.scene.station import Station, StationSpec
from modelctl.tomltable import Table as _Table
from modelctl.tomltable import check_sections, read_toml


def scene_path_for(urdf: str | Path) -> Path:
    """The scene file that belongs to ``urdf``: same folder, ``<stem>.scene.toml``."""
    p = Path(urdf)
    return p.with_name(p.stem + ".scene.toml")


@dataclass(frozen=True)
class Scene:
    """Stations in task order, the cut tolerance (m: a wire is cut when the cutter tip is
    this close to it as the cut button is pressed) and the clearance (m) the guard keeps
    between every sphere of the arm and every station."""

    path: Path | None
    stations: tuple[Station, ...]
    cut_tolerance: float = 0.012
    station_margin: float = 0.005

    @property
    def obstacles(self) -> tuple[Box, ...]:
        return tuple(b for s in self.stations for b in s.boxes)

    def station(self, name: str) -> Station:
        for s in self.stations:
            if s.name == name:
                return s
        raise ConfigError(f"the scene has no station {name!r}; it has "
                          f"{', '.join(s.name for s in self.stations)}")

    @classmethod
    def empty(cls) -> Scene:
        return cls(None, ())

    @classmethod
    def load(cls, path: str | Path, table_height: float) -> Scene:
        """Read and check a scene file; stations stand on the table at ``table_height``."""
        path = Path(path)
        if not path.exists():
            raise ConfigError(f"{path}: no such scene file; give --scene PATH or copy "
                              "urdf/schunk_5dof.scene.toml beside your URDF")
        raw = read_toml(path)
        check_sections(path, raw, ("task", "station"), "[task], [[station]]")
        task = _Table(path, "task", raw.get("task", {}))
        tolerance = task.number_or("cut_tolerance", 0.012, positive=True)
        margin = task.number_or("station_margin", 0.005, minimum=0.0)
        task.done()
        entries = raw.get("station", [])
        if not isinstance(entries, list) or not all(isinstance(e, dict) for e in entries):
            raise ConfigError(f"{path}: [[station]] must be an array of tables")
        stations = []
        for k, entry in enumerate(entries):
            spec = _station_spec(path, k, entry)
            if spec.wires * spec.spacing > spec.plate[1] + 1e-12:
                raise ConfigError(f"{path}: [[station]] {spec.name}: {spec.wires} wires "
                                  f"{spec.spacing} m apart do not fit on a plate "
                                  f"{spec.plate[1]} m wide; widen plate or lower spacing")
            if tolerance >= spec.spacing / 2.0:
                raise ConfigError(f"{path}: [task] cut_tolerance = {tolerance} m must be below "
                                  f"half the wire spacing of station {spec.name} "
                                  f"({spec.spacing / 2} m), or one cut could take two wires")
            stations.append(Station.build(spec, table_height))
        names = [s.name for s in stations]
        if len(set(names)) != len(names):
            raise ConfigError(f"{path}: station names {names} must be unique")
        return cls(path, tuple(stations), tolerance, margin)


def _station_spec(path: Path, k: int, entry: dict[str, Any]) -> StationSpec:
    name = entry.get("name")
    t = _Table(path, f"station {name or k}", entry)
    name = t.string("name", required=True) or ""
    wires = t.integer_or("wires", 5, minimum=1)
    red = t.integer_or("red", wires // 2, minimum=0)
    if red >= wires:
        raise ConfigError(f"{path}: [[station]] {name}: red = {red} must be a wire index "
                          f"0 … {wires - 1}")
    tilt = t.number_or("tilt", 0.0, minimum=0.0)
    if tilt > math.pi / 2 + 1e-9:
        raise ConfigError(f"{path}: [[station]] {name}: tilt = {tilt} rad must be in "
                          "0 … π/2 (flat … vertical)")
    plate = t.vector("plate", 3) or (0.22, 0.18, 0.006)
    clamp = t.vector("clamp", 2) or (0.02, 0.06)
    if min(plate) <= 0 or min(clamp) <= 0:
        raise ConfigError(f"{path}: [[station]] {name}: plate and clamp sizes must be "
                          "positive lengths (m)")
    knockable = t.boolean("knockable", tilt > 1e-6)
    spec = StationSpec(
        name=name, distance=t.number("distance", positive=True), azimuth=t.number("azimuth"),
        tilt=tilt, wires=wires, red=red,
        spacing=t.number_or("spacing", 0.03, positive=True),
        length=t.number_or("length", 0.18, positive=True),
        standoff=t.number_or("standoff", 0.04, positive=True),
        plate=plate, clamp=clamp, knockable=knockable)
    t.done()
    if spec.length + 2 * spec.clamp[0] > spec.plate[0] + 1e-12:
        raise ConfigError(f"{path}: [[station]] {name}: wires of {spec.length} m and two "
                          f"clamps of {spec.clamp[0]} m do not fit on a plate "
                          f"{spec.plate[0]} m long")
    return spec
