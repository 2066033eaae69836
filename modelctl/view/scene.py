"""The 3D scene of a session in a viser server: drawn once, then moved by :meth:`ArmScene.show`.

What is drawn: the arm from its URDF at the measured configuration (the collision
geometry, and the visual geometry where it differs), the commanded configuration as a
translucent ghost arm, the sphere model of the guard (a toggle), the table, the wire
stations with their wires (red / black; a cut wire is drawn with a gap; a station knocked
over turns into a faint outline), the cutter tip's trail, and the guard's picture: the
verdict, the nearest sphere pair as a line with its distance, and the table clearance as
a line from the lowest point of the arm down to the table.

The guard's picture is recomputed here from the configuration (the same sphere model and
table rule the guard uses, a copy of its own), so a live session and a replayed run
folder show the same thing. The only controls on the page are display toggles of this
scene: nothing here can reach the loop.
"""

from __future__ import annotations

import math
from collections.abc import Callable
from typing import Any

import numpy as np
import pinocchio as pin

from modelctl.config import RobotConfig
from modelctl.model import RobotModel
from modelctl.safety.guard import SafetyGuard
from modelctl.scene.scene import Scene
from modelctl.view.frame import Layout, ViewState
from modelctl.view.trail import Trail

#: colours (RGB 0-255): the arm is a saturated orange the browser test looks for
ARM_COLOUR = (255, 120, 0)
GHOST_COLOUR = (60, 140, 255)
SPHERE_COLOUR = (40, 200, 90)
TABLE_COLOUR = (205, 205, 200)
PLATE_COLOUR = (170, 175, 190)
RED_WIRE = (220, 20, 20)
BLACK_WIRE = (25, 25, 25)
TRAIL_COLOUR = (120, 40, 200)
FORCE_COLOUR = (230, 0, 150)
#: the force arrow's length per newton of force feedback, m (2 N: 10 cm)
ARROW_M_PER_N = 0.05
#: points kept in the cutter tip's trail (20 per chunk)
TRAIL_POINTS = 600
#: the gap drawn in a cut wire, m
CUT_GAP = 0.012
WIRE_RADIUS = 0.002
#: the status line the browser test waits for: it is set once everything is drawn
LOADED = "Robot loaded: {robot} ({n} collision objects). Scene loaded: {scene}."


def _rgba(rgb: tuple[int, int, int], alpha: float) -> list[float]:
    return [rgb[0] / 255.0, rgb[1] / 255.0, rgb[2] / 255.0, alpha]


def _wxyz(rotation: np.ndarray) -> np.ndarray:
    x, y, z, w = pin.Quaternion(np.asarray(rotation, dtype=float)).coeffs()
    return np.array([w, x, y, z])


def _geometry_key(obj: Any) -> tuple[Any, ...]:
    """What a geometry object looks like: its joint, placement, shape and size."""
    g = obj.geometry
    shape: tuple[Any, ...] = (type(g).__name__,)
    for attr in ("halfSide", "radius", "halfLength"):
        if hasattr(g, attr):
            shape += (tuple(np.round(np.atleast_1d(getattr(g, attr)), 9)),)
    if obj.meshPath:
        shape += (obj.meshPath, tuple(np.round(obj.meshScale, 9)))
    M = obj.placement
    return (int(obj.parentJoint), tuple(np.round(M.translation, 9)),
            tuple(np.round(M.rotation.ravel(), 9)), shape)


def visual_model_if_different(model: RobotModel) -> tuple[pin.GeometryModel, str]:
    """The URDF's visual geometry if it differs from the collision geometry (else an empty
    model) and a note saying which."""
    try:
        visual = pin.buildGeomFromUrdf(model.pin, str(model.urdf.path), pin.GeometryType.VISUAL)
    except (ValueError, RuntimeError) as exc:
        return pin.GeometryModel(), f"visual geometry not loaded ({str(exc).splitlines()[0]})"
    a = sorted(_geometry_key(o) for o in model.geometry.geometryObjects)
    b = sorted(_geometry_key(o) for o in visual.geometryObjects)
    if a == b or not b:
        return pin.GeometryModel(), "visual geometry = collision geometry"
    return visual, f"visual geometry differs ({len(b)} objects): shown too"


class ArmScene:
    """Draws the session in ``server`` (a ``viser.ViserServer``) once; :meth:`show` moves it."""

    def __init__(self, server: Any, model: RobotModel, config: RobotConfig, scene: Scene,
                 layout: Layout) -> None:
        from pinocchio.visualize import ViserVisualizer

        self.server = server
        self.model = model
        self.scene = scene
        self.layout = layout
        self.controls: list[tuple[str, str]] = []
        if layout.nv != model.nv:
            raise ValueError(f"layout has {layout.nv} joints, the model {model.nv}")
        self._q_pin = np.zeros(model.pin.nq)
        sc, gui = server.scene, server.gui
        server.initial_camera.position = (1.25, -1.05, 0.8)
        server.initial_camera.look_at = (0.45, 0.0, 0.15)
        table = config.safety.table if config.safety is not None else None
        self.table_height = table.height if table is not None else 0.0
        sc.add_box("/table", color=TABLE_COLOUR, dimensions=(1.8, 1.8, 0.02),
                   position=(0.4, 0.0, self.table_height - 0.0101), cast_shadow=False)

        # the arm (measured), its visual geometry where it differs, and the ghost (command)
        self.visual, self.visual_note = visual_model_if_different(model)
        self.arm = ViserVisualizer(model.pin, model.geometry, self.visual)
        self.arm.initViewer(viewer=server)
        self.arm.loadViewerModel("/arm", collision_color=_rgba(ARM_COLOUR, 1.0))
        self.arm.displayCollisions(True)
        self.has_visual = len(self.visual.geometryObjects) > 0
        self.arm.displayVisuals(self.has_visual)
        self.ghost = ViserVisualizer(model.pin, model.geometry, pin.GeometryModel())
        self.ghost.initViewer(viewer=server)
        self.ghost.loadViewerModel("/ghost", collision_color=_rgba(GHOST_COLOUR, 0.3))
        self.ghost.displayCollisions(True)

        # the guard's own rules, rebuilt here: the sphere model and the table
        self.guard = SafetyGuard.from_config(model, config, qp=False)
        self.spheres = self.guard.spheres
        self.state = self.guard.state
        self.table_rule = next((r for r in self.guard.rules if r.name == "table"), None)
        self.sphere_handles = []
        if self.spheres is not None:
            for k, r in enumerate(self.spheres.radii):
                self.sphere_handles.append(sc.add_icosphere(
                    f"/spheres/{k}", radius=float(r), color=SPHERE_COLOUR, opacity=0.35,
                    subdivisions=2, visible=False, cast_shadow=False))
        self.pair_line = sc.add_line_segments("/guard/pair", np.zeros((1, 2, 3)),
                                              (0, 160, 0), thickness=0.004, visible=False)
        self.pair_label = sc.add_label("/guard/pair_label", "", visible=False)
        self.table_line = sc.add_line_segments("/guard/table", np.zeros((1, 2, 3)),
                                               (0, 90, 200), thickness=0.003, visible=False)
        self.table_label = sc.add_label("/guard/table_label", "", visible=False)

        # stations and wires
        self._station_handles: list[tuple[list[Any], list[Any]]] = []
        self._wire_handles: list[tuple[Any, Any, Any]] = []
        for s in scene.stations:
            solid, lost = [], []
            for b in s.boxes:
                pos, q = b.pose[:3, 3], _wxyz(b.pose[:3, :3])
                solid.append(sc.add_box(f"/stations/{b.name}", color=PLATE_COLOUR,
                                        dimensions=tuple(b.size), wxyz=q, position=pos))
                lost.append(sc.add_box(f"/stations/{b.name}_lost", color=PLATE_COLOUR,
                                       dimensions=tuple(b.size), wxyz=q, position=pos,
                                       wireframe=True, visible=False))
            self._station_handles.append((solid, lost))
            for w in s.wires:
                colour = RED_WIRE if w.red else BLACK_WIRE
                ab = w.b - w.a
                u = ab / np.linalg.norm(ab)
                mid = w.midpoint
                whole = self._wire(f"/stations/{s.name}/wire{w.index}", w.a, w.b, colour)
                left = self._wire(f"/stations/{s.name}/wire{w.index}_cut_a", w.a,
                                  mid - u * CUT_GAP / 2, colour, visible=False)
                right = self._wire(f"/stations/{s.name}/wire{w.index}_cut_b",
                                   mid + u * CUT_GAP / 2, w.b, colour, visible=False)
                self._wire_handles.append((whole, left, right))
        if len(self._wire_handles) != layout.n_wires or len(scene.stations) != layout.n_stations:
            raise ValueError("the layout does not match the scene's stations and wires")

        # the cutter tip and its trail
        self.tip_handle = sc.add_icosphere("/tip", radius=0.006, color=TRAIL_COLOUR,
                                           subdivisions=1, cast_shadow=False)
        self.trail = Trail(sc, "/trail", TRAIL_COLOUR, chunk=20, chunks=TRAIL_POINTS // 20 - 1)
        # the force feedback at the tip: an arrow along the way it pulls the tip
        self.force_arrow = self._arrow(np.zeros(3), np.array([0.0, 0.0, 1e-3]), False)
        self.force_label = sc.add_label("/force/label", "", visible=False)
        self._force_on = True

        # the panel: what is loaded, the verdict and the guard's figures; display toggles
        n_wires = sum(len(s.wires) for s in scene.stations)
        scene_text = (f"{len(scene.stations)} stations, {n_wires} wires" if scene.stations
                      else "no stations")
        self._loaded_text = LOADED.format(robot=model.name, n=len(model.geometry.geometryObjects),
                                          scene=scene_text)
        self.status = gui.add_markdown("Loading…")
        self.readout = gui.add_markdown("")
        with gui.add_folder("Display"):
            self._toggle("sphere model", False, self._show_spheres)
            self._toggle("ghost arm (command)", True,
                         lambda v: self.ghost.displayCollisions(v))
            self._toggle("cutter tip trail", True, self._show_trail)
            if self.has_visual:
                self._toggle("visual geometry", True, lambda v: self.arm.displayVisuals(v))
            self._toggle("guard lines", True, self._show_guard_lines)
            self._toggle("force feedback arrow", True, self._show_force)
        self._spheres_on = False
        self._guard_on = True
        self.note = gui.add_markdown(f"<small>{self.visual_note}</small>")
        self.status.content = self._loaded_text

    # -- building ---------------------------------------------------------------------
    def _wire(self, name: str, a: np.ndarray, b: np.ndarray, colour: tuple[int, int, int],
              visible: bool = True) -> Any:
        import trimesh

        mesh = trimesh.creation.cylinder(radius=WIRE_RADIUS, segment=np.array([a, b]),
                                         sections=10)
        return self.server.scene.add_mesh_simple(name, mesh.vertices, mesh.faces, color=colour,
                                                 visible=visible, cast_shadow=False)

    def _arrow(self, start: np.ndarray, end: np.ndarray, visible: bool) -> Any:
        return self.server.scene.add_arrows(
            "/force/arrow", np.array([[start, end]]), FORCE_COLOUR, shaft_radius=0.003,
            head_radius=0.008, head_length=0.015, visible=visible)

    def _toggle(self, label: str, initial: bool, apply: Callable[[bool], None]) -> None:
        """A checkbox that changes only what this scene shows."""
        box = self.server.gui.add_checkbox(label, initial)
        box.on_update(lambda _event: apply(bool(box.value)))
        self.controls.append(("checkbox", label))

    def _show_spheres(self, on: bool) -> None:
        self._spheres_on = on
        for h in self.sphere_handles:
            h.visible = on

    def _show_trail(self, on: bool) -> None:
        self.trail.show(on)

    def _show_force(self, on: bool) -> None:
        self._force_on = on
        if not on:
            self.force_arrow.visible = self.force_label.visible = False

    def _draw_force(self, v: ViewState) -> None:
        """The force feedback as the arm feels it (:attr:`ViewState.push`), at the tip."""
        n = float(np.linalg.norm(v.push))
        if not (self._force_on and n > 0.0):
            self.force_arrow.visible = self.force_label.visible = False
            return
        end = v.tip + v.push * ARROW_M_PER_N
        self.force_arrow = self._arrow(v.tip.copy(), end, True)
        self.force_label.text = f"{n:.2f} N"
        self.force_label.position = end
        self.force_label.visible = True

    def _show_guard_lines(self, on: bool) -> None:
        self._guard_on = on
        for h in (self.pair_line, self.pair_label, self.table_line, self.table_label):
            h.visible = on

    # -- per picture ------------------------------------------------------------------
    def reset_trail(self, points: np.ndarray | None = None) -> None:
        """Empty the trail, or set it to ``points`` (N, 3) (the replay's recent past)."""
        self.trail.reset(points)

    def _pin_q(self, q: np.ndarray) -> np.ndarray:
        return self.model.to_pinocchio(q, self._q_pin)

    def guard_picture(self, q: np.ndarray) -> dict[str, Any]:
        """The nearest sphere pair (names, surface points, distance) and the table
        clearance (lowest point, distance) at ``q``."""
        st = self.state.evaluate(q, q, 0.01)
        out: dict[str, Any] = {"pair": None, "table": None}
        sp = self.spheres
        if sp is not None and st.worst_pair >= 0:
            k = st.worst_pair
            i, j = int(sp.pair_i[k]), int(sp.pair_j[k])
            ci, cj = st.centres[i], st.centres[j]
            d = cj - ci
            n = float(np.linalg.norm(d))
            u = d / n if n > 0 else np.zeros(3)
            gap = n - sp.radii[i] - sp.radii[j]
            out["pair"] = {"a": sp.names[i], "b": sp.names[j],
                           "pa": ci + u * sp.radii[i], "pb": cj - u * sp.radii[j],
                           "distance": float(gap), "margin": float(st.pair_margins[k])}
        rule = self.table_rule
        if rule is not None:
            pts = st.points[rule.first:]
            lift = rule.lift - rule.z_min               # the sphere radii, 0 for points
            low = pts[:, 2] - lift - self.table_height
            m = int(np.argmin(low))
            bottom = pts[m].copy()
            bottom[2] -= lift[m]
            floor = bottom.copy()
            floor[2] = self.table_height
            out["table"] = {"point": rule.names[m], "from": bottom, "to": floor,
                            "distance": float(low[m])}
        return out

    def show(self, v: ViewState, ghost: bool = True) -> dict[str, Any]:
        """Move everything to the state ``v``; returns the guard's picture."""
        picture = self.guard_picture(v.q_meas)
        with self.server.atomic():
            self.arm.display(self._pin_q(v.q_meas))
            if ghost:
                self.ghost.display(self._pin_q(v.q_ghost))
            if self._spheres_on:
                for h, c in zip(self.sphere_handles, self.state.centres, strict=True):
                    h.position = c
            self.tip_handle.position = v.tip
            self.trail.add(v.tip)
            self._draw_guard(picture)
            self._draw_force(v)
            for k, (solid, lost) in enumerate(self._station_handles):
                up = v.standing[k] > 0.5
                for h in solid:
                    h.visible = up
                for h in lost:
                    h.visible = not up
            for k, (whole, left, right) in enumerate(self._wire_handles):
                cut = v.cut[k] > 0.5
                whole.visible = not cut
                left.visible = right.visible = cut
            self.readout.content = self.readout_text(v, picture)
        return picture

    def _draw_guard(self, picture: dict[str, Any]) -> None:
        pair, table = picture["pair"], picture["table"]
        on = self._guard_on
        if pair is not None:
            colour = (0, 160, 0) if pair["margin"] > 0.02 else (
                (230, 140, 0) if pair["margin"] > 0 else (220, 0, 0))
            self.pair_line = self.server.scene.add_line_segments(
                "/guard/pair", np.array([[pair["pa"], pair["pb"]]]), colour, thickness=0.004,
                visible=on)
            self.pair_label.text = f"{pair['distance'] * 1000:.1f} mm"
            self.pair_label.position = (pair["pa"] + pair["pb"]) / 2
            self.pair_label.visible = on
        if table is not None:
            self.table_line.visible = on
            self.table_line.points = np.array([[table["from"], table["to"]]])
            self.table_label.text = f"{table['distance'] * 1000:.1f} mm"
            self.table_label.position = table["from"]
            self.table_label.visible = on

    def readout_text(self, v: ViewState, picture: dict[str, Any]) -> str:
        pair, table = picture["pair"], picture["table"]
        lines = [f"**t** {v.t:.2f} s, cycle {v.cycles}, "
                 f"{'engaged' if v.engaged else 'deadman released'}",
                 f"**verdict** `{v.status}`"]
        if pair is not None:
            lines.append(f"**nearest sphere pair** {pair['a']} – {pair['b']}: "
                         f"{pair['distance'] * 1000:.1f} mm apart "
                         f"(guard margin {pair['margin'] * 1000:.1f} mm)")
        if table is not None:
            lines.append(f"**table clearance** {table['distance'] * 1000:.1f} mm "
                         f"({table['point']})")
        stations = [m for n, m in zip(self.layout.rule_names, v.margins, strict=True)
                    if n.startswith("station:") and math.isfinite(m)]
        if stations:
            lines.append(f"**station margin** {min(stations) * 1000:.1f} mm")
        push = float(np.linalg.norm(v.push))
        if push > 0.0:
            lines.append(f"**force feedback** {push:.2f} N on the stylus")
        return "\n\n".join(lines)
