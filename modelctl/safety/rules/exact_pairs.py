"""Self-collision of the link pairs the spheres cannot resolve, on their exact geometry (issue 12).

Some link pairs of a URDF arm pass within a few millimetres of each other in most
configurations (the UR5's forearm and wrist 2, the Panda's link 5 and link 7): spheres with
clearance and buffer overlap there although the geometry is apart, so the sphere model
cannot tell them apart. ``[self_collision] exact = [["link_a", "link_b"], ...]`` lists
such pairs; for them this rule measures coal's distance between the collision elements of
the two bodies (every element of one against every element of the other) and keeps

    margin = d - exact_buffer - TOLERANCE >= 0,

the same form as a sphere pair (thesis §8.2: |c_i - c_j| - r_i - r_j - buffer). The sphere
model skips these pairs (:meth:`SphereModel.from_settings`).

Two stages per element pair, both built once:

1. the **convex hulls** (primitives are their own hull), coal's GJK/EPA: a hull contains
   its mesh, so the hull distance is never larger than the mesh distance (negative:
   penetration depth of the hulls). If it is at least the safety distance the pair is
   apart by at least that much, and the hull distance is the (conservative) margin.
   Measured on the UR5 and Panda pairs: 3-14 µs per element pair.
2. else, if an element is not convex (its mesh has less volume than its hull), the
   **BVH mesh** distance (coal's exact triangle distance, 0 when the surfaces intersect),
   100-500 µs per element pair. The hull alone would reject 30 % of the configurations
   where the UR5's non-convex links are apart (their hulls overlap); the mesh resolves
   them, and it is only computed where the hulls come closer than the safety distance.

Soundness: the margin never exceeds the exact distance of the collision geometry minus
the safety distance: stage 1 because hull distance <= mesh distance, stage 2 because it is
the exact distance, and TOLERANCE covers GJK's. The boolean collision path of coal is not
used (see :mod:`..verify`: it misses some collisions). A limit shared with every
mesh-based check here (coal's collision checks included): a mesh is a surface, so stage 2
would not see one element wholly inside the other without their surfaces crossing;
between two such configurations the surfaces must cross.

The QP rows, one per element pair, from coal's witness points p_a, p_b and the unit
normal n from p_a to p_b (coal's normal when the two coincide):
d + n^T (J_b(p_b) - J_a(p_a)) dq >= exact_buffer, with J the position Jacobians of the
witness points (:mod:`..point_jacobians`, mimic joints included).
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass

import coal
import numpy as np

from modelctl.errors import ConfigError
from modelctl.model import RobotModel
from modelctl.safety.point_jacobians import PointJacobians
from modelctl.safety.rules.base import Rule
from modelctl.safety.spheres import body_names, neighbours
from modelctl.safety.state import SafetyState
from modelctl.safety.verdict import Status

#: subtracted from every distance (m): coal's GJK/EPA tolerance is 1e-6
TOLERANCE = 1e-5
#: a mesh whose volume is at least this fraction of its hull's is its hull (convex)
CONVEX = 1.0 - 1e-3


@dataclass(frozen=True, eq=False)
class Element:
    """One collision element of an exact pair's body, in its joint's frame."""

    name: str
    joint: int
    rotation: np.ndarray            # (3, 3) element frame in the joint frame
    translation: np.ndarray         # (3,)
    hull: coal.CollisionGeometry    # convex: the primitive itself, or the mesh's hull
    mesh: coal.CollisionGeometry | None   # the BVH mesh, None where the hull is exact


def _element(obj: object) -> Element:
    g = obj.geometry                                   # type: ignore[attr-defined]
    mesh = None
    hull = g
    if isinstance(g, coal.BVHModelBase):
        copy = g.clone()
        copy.buildConvexHull(True, "Qt")
        hull = copy.convex
        if abs(g.computeVolume()) < CONVEX * abs(hull.computeVolume()):
            mesh = g
    M = obj.placement                                  # type: ignore[attr-defined]
    return Element(obj.name, int(obj.parentJoint),     # type: ignore[attr-defined]
                   np.array(M.rotation), np.array(M.translation), hull, mesh)


def joint_of_links(model: RobotModel) -> dict[str, int]:
    """The joint (body) that carries each link, links merged by fixed joints included."""
    out = {link: j for j, link in enumerate(body_names(model))}
    for f in model.pin.frames:
        out.setdefault(f.name, int(f.parentJoint))
    return out


class ExactPairs(Rule):
    """coal distance - safety distance >= 0 for every element pair of the exact link pairs.

    ``pairs`` name links of the URDF; ``where`` (the configuration file) prefixes errors.
    ``meshes=False`` keeps stage 1 only (the hulls: faster, more false alarms; for
    measurements).
    """

    name = "exact_pairs"
    status = Status.REJECTED_SELF_COLLISION

    def __init__(self, model: RobotModel, pairs: Sequence[tuple[str, str]], buffer: float,
                 meshes: bool = True, where: str = "") -> None:
        self.model = model
        self.buffer = float(buffer)
        self.meshes = meshes
        where = f"{where or model.urdf.path}: [self_collision] exact"
        joints = joint_of_links(model)
        bodies = body_names(model)
        objs = model.geometry.geometryObjects
        elements: dict[int, Element] = {}
        geometry_pairs: list[tuple[int, int]] = []
        codes: list[str] = []
        self.body_pairs: tuple[tuple[str, str], ...] = ()
        seen: list[tuple[str, str]] = []
        for a, b in pairs:
            for link in (a, b):
                if link not in joints:
                    raise ConfigError(f"{where} names link '{link}', which the URDF does not "
                                      "have; correct the name or remove the pair")
            ja, jb = joints[a], joints[b]
            if ja == jb or neighbours(model, ja, jb):
                raise ConfigError(f"{where} pairs '{a}' and '{b}', which are "
                                  f"{'one body' if ja == jb else 'adjacent'} (they touch at "
                                  "their joint and are never checked); remove the pair")
            ga = [k for k, o in enumerate(objs) if int(o.parentJoint) == ja]
            gb = [k for k, o in enumerate(objs) if int(o.parentJoint) == jb]
            if not ga or not gb:
                link = a if not ga else b
                raise ConfigError(f"{where} pairs '{a}' and '{b}', but '{link}' carries no "
                                  "collision geometry; remove the pair")
            code = f"{bodies[ja]}-{bodies[jb]}"
            seen.append((bodies[ja], bodies[jb]))
            for x in ga:
                for y in gb:
                    if (x, y) in geometry_pairs or (y, x) in geometry_pairs:
                        continue
                    for k in (x, y):
                        if k not in elements:
                            elements[k] = _element(objs[k])
                    geometry_pairs.append((x, y))
                    codes.append(code)
        self.body_pairs = tuple(dict.fromkeys(seen))
        self.elements = elements
        self.geometry_pairs = tuple(geometry_pairs)
        self.codes = tuple(codes)
        self.names = tuple(f"{elements[x].name} ~ {elements[y].name}"
                           for x, y in geometry_pairs)
        self.rows = len(geometry_pairs)
        n = self.rows
        # built once: transforms, requests and results, the per-pair buffers
        self._transforms = {k: coal.Transform3s() for k in elements}
        self._transform_list = [self._transforms[k] for k in elements]
        self._element_joints = np.array([e.joint for e in elements.values()], dtype=int)
        self._element_R = np.array([e.rotation for e in elements.values()]).reshape(-1, 3, 3)
        self._element_t = np.array([e.translation for e in elements.values()]).reshape(-1, 3)
        self._R = np.zeros((len(elements), 3, 3))
        self._t = np.zeros((len(elements), 3))
        self._request = coal.DistanceRequest()
        self._results = [coal.DistanceResult() for _ in range(n)]
        #: per element pair: distance (m), witness points (world) and normal a -> b (filled
        #: by :meth:`linearize`), whether the mesh stage ran
        self.distances = np.zeros(n)
        self.margins = np.zeros(n)
        self.witness_a = np.zeros((n, 3))
        self.witness_b = np.zeros((n, 3))
        self.normals = np.zeros((n, 3))
        self.on_mesh = np.zeros(n, dtype=bool)
        self._q = np.full(model.nv, np.nan)
        self._worst = -1
        self._jacobians = PointJacobians(model)
        self._Ja = np.zeros((3, model.nv))
        self._Jb = np.zeros((3, model.nv))
        self._n = np.zeros(3)
        self._state: SafetyState | None = None

    # -- evaluation ---------------------------------------------------------------------
    def _place(self, placements: np.ndarray) -> None:
        """Each element's world placement from the joints' (rotation row-major, origin),
        all elements in two batched products."""
        H = placements[self._element_joints]                       # (E, 12)
        Rj = H[:, :9].reshape(-1, 3, 3)
        np.matmul(Rj, self._element_R, out=self._R)
        np.matmul(Rj, self._element_t[:, :, None], out=self._t[:, :, None])
        self._t += H[:, 9:12]
        for i, T in enumerate(self._transform_list):
            T.setRotation(self._R[i])
            T.setTranslation(self._t[i])

    def _distance(self, k: int, a: coal.CollisionGeometry, b: coal.CollisionGeometry,
                  x: int, y: int) -> float:
        r = self._results[k]
        r.clear()
        return float(coal.distance(a, self._transforms[x], b, self._transforms[y],
                                   self._request, r))

    def _witnesses(self) -> None:
        """Witness points and normals of the last evaluation, from coal's results (only
        the QP rows need them; a check does not pay for copying them)."""
        for k, r in enumerate(self._results):
            self.witness_a[k] = r.getNearestPoint1()
            self.witness_b[k] = r.getNearestPoint2()
            self.normals[k] = r.normal

    def evaluate(self, q: np.ndarray, placements: np.ndarray) -> float:
        """Every element pair's distance and margin at ``q`` (joint placements given)."""
        self._place(placements)
        limit = self.buffer + TOLERANCE
        for k, (x, y) in enumerate(self.geometry_pairs):
            ex, ey = self.elements[x], self.elements[y]
            d = self._distance(k, ex.hull, ey.hull, x, y)
            mesh = (self.meshes and d < limit
                    and (ex.mesh is not None or ey.mesh is not None))
            if mesh:
                d = self._distance(k, ex.mesh or ex.hull, ey.mesh or ey.hull, x, y)
            self.on_mesh[k] = mesh
            self.distances[k] = d
        np.subtract(self.distances, limit, out=self.margins)
        self._q[:] = q
        self._worst = int(np.argmin(self.margins)) if self.rows else -1
        return float(self.margins[self._worst]) if self.rows else np.inf

    def _ensure(self, state: SafetyState) -> None:
        if not np.array_equal(self._q, state.q):
            self.evaluate(state.q, state.placements)

    def batch_margin(self, Q: np.ndarray) -> np.ndarray:
        """The rule's margin (N,) at configurations ``Q`` (N, nv) (for verification)."""
        if self._state is None:
            self._state = SafetyState(self.model, None)
        out = np.empty(Q.shape[0])
        for n, q in enumerate(Q):
            s = self._state.evaluate(q, q, 1.0)
            out[n] = self.evaluate(s.q, s.placements)
        return out

    # -- the Rule interface -------------------------------------------------------------
    def margin(self, state: SafetyState) -> float:
        return self.evaluate(state.q, state.placements)

    def detail(self, state: SafetyState) -> str:
        self._ensure(state)
        k = self._worst
        if k < 0:
            return ""
        x, y = self.geometry_pairs[k]
        convex = self.elements[x].mesh is None and self.elements[y].mesh is None
        how = ("meshes" if self.on_mesh[k] else "convex geometry" if convex
               else "convex hulls")
        return (f"{self.names[k]} ({self.codes[k]}): distance {self.distances[k]:.4f} m "
                f"({how}), safety distance {self.buffer:.4f} m")

    def pair(self, state: SafetyState) -> str | None:
        self._ensure(state)
        return self.codes[self._worst] if self._worst >= 0 else None

    def linearize(self, state: SafetyState, G: np.ndarray, h: np.ndarray, tighten: float
                  ) -> None:
        # margin_k + n^T (J_b(p_b) - J_a(p_a)) dq >= tighten
        #   <=>  n^T (J_a(p_a) - J_b(p_b)) dq <= margin_k - tighten
        if not self.rows:
            return
        self._ensure(state)
        self._witnesses()
        self._jacobians.update(state.q)
        for k, (x, y) in enumerate(self.geometry_pairs):
            n = self._n
            np.subtract(self.witness_b[k], self.witness_a[k], out=n)
            length = math.sqrt(n[0] * n[0] + n[1] * n[1] + n[2] * n[2])
            if self.distances[k] > 0.0 and length > 1e-9:
                n /= length
            else:                                    # touching: coal's normal
                n[:] = self.normals[k]
            self._jacobians.point(self.elements[x].joint, self.witness_a[k], self._Ja)
            self._jacobians.point(self.elements[y].joint, self.witness_b[k], self._Jb)
            np.subtract(self._Ja, self._Jb, out=self._Ja)
            np.matmul(n, self._Ja, out=G[k])
            h[k] = self.margins[k] - tighten
