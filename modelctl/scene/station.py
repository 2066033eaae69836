"""A wire station of thesis §4.6 (Figure 4.6, 9.1): a plate, two clamps, five wires.

The thesis gives no dimensions or positions; these are modelctl's choices, documented in
``docs/scene.md``. A station's own frame has its origin at the centre of the plate's top
face, x along the wires, y across them (the wires lie side by side along y), z the plate's
normal. It is placed by ``distance`` and ``azimuth`` (the base angle) from the arm's base
axis and tilted by ``tilt`` about its x axis, so that the normal leans toward the arm:
tilt 0 lies flat on the table, π/4 is the 45° station, π/2 the vertical one. The plate
rests on the table (its lowest edge at the table height).
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from modelctl.scene.obstacle import Box
from modelctl.scene.wire import Wire


@dataclass(frozen=True)
class StationSpec:
    """The parameters of one station (m, rad), as read from the scene file."""

    name: str
    distance: float
    azimuth: float
    tilt: float = 0.0
    wires: int = 5
    red: int = 2
    spacing: float = 0.03
    length: float = 0.18
    standoff: float = 0.04
    plate: tuple[float, float, float] = (0.22, 0.18, 0.006)
    clamp: tuple[float, float] = (0.02, 0.06)      # thickness along x, height above plate
    knockable: bool | None = None                  # default: tilted stations can fall


@dataclass(frozen=True)
class Station:
    """One station's geometry: its frame (4×4 in the base frame), obstacle boxes (plate and
    two clamps), wires, and whether the arm knocks it over by touching it (§9.1)."""

    name: str
    frame: np.ndarray
    boxes: tuple[Box, ...]
    wires: tuple[Wire, ...]
    knockable: bool

    @property
    def red_wire(self) -> Wire:
        return next(w for w in self.wires if w.red)

    @property
    def normal(self) -> np.ndarray:
        """The plate's outward normal: the direction from which the wires are reached."""
        return self.frame[:3, 2].copy()

    @classmethod
    def build(cls, spec: StationSpec, table_height: float) -> Station:
        """The station of ``spec`` standing on a table at ``table_height`` (m)."""
        ca, sa = math.cos(spec.azimuth), math.sin(spec.azimuth)
        radial = np.array([ca, sa, 0.0])
        tangent = np.array([-sa, ca, 0.0])
        up = np.array([0.0, 0.0, 1.0])
        ct, st = math.cos(spec.tilt), math.sin(spec.tilt)
        # tilt about x (= tangent): the normal leans toward the arm (-radial)
        x = tangent
        z = ct * up - st * radial
        y = np.cross(z, x)
        R = np.column_stack([x, y, z])
        px, py, pz = spec.plate
        # the plate box (centre half a thickness below the top face) rests on the table:
        # its lowest point is at -(py/2) sin(tilt) - (pz/2 + pz/2) cos(tilt) below the top
        # face centre along world z; the clamps reach no lower than the plate
        drop = (py / 2.0) * abs(st) + pz * ct
        origin = spec.distance * radial + np.array([0.0, 0.0, table_height + drop])
        frame = np.eye(4)
        frame[:3, :3], frame[:3, 3] = R, origin

        def box(name: str, centre_local: tuple[float, float, float],
                size: tuple[float, float, float]) -> Box:
            pose = np.eye(4)
            pose[:3, :3] = R
            pose[:3, 3] = origin + R @ np.asarray(centre_local)
            return Box(f"{spec.name}/{name}", pose, np.asarray(size))

        cx, ch = spec.clamp
        reach = spec.length / 2.0 + cx / 2.0
        boxes = (box("plate", (0.0, 0.0, -pz / 2.0), (px, py, pz)),
                 box("clamp_left", (-reach, 0.0, ch / 2.0), (cx, py, ch)),
                 box("clamp_right", (reach, 0.0, ch / 2.0), (cx, py, ch)))
        wires = []
        for k in range(spec.wires):
            yk = (k - (spec.wires - 1) / 2.0) * spec.spacing
            a = origin + R @ np.array([-spec.length / 2.0, yk, spec.standoff])
            b = origin + R @ np.array([spec.length / 2.0, yk, spec.standoff])
            wires.append(Wire(spec.name, k, k == spec.red, a, b))
        knockable = spec.knockable if spec.knockable is not None else spec.tilt > 1e-6
        frame.setflags(write=False)
        return cls(spec.name, frame, boxes, tuple(wires), knockable)
