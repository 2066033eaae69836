"""Self-collision of the link pairs the spheres cannot resolve, on convex pieces (issues 12, 21).

Some link pairs of a URDF arm pass within a few millimetres of each other in most
configurations (the UR5's forearm and wrist 2, the Panda's link 5 and link 7): spheres with
clearance and buffer overlap there although the geometry is apart, so the sphere model
cannot tell them apart. ``[self_collision] exact = [["link_a", "link_b"], ...]`` lists
such pairs; for them this rule bounds the distance between the collision elements of the
two bodies (every element of one against every element of the other) from below and keeps

    margin = d - exact_buffer - TOLERANCE >= 0,

the same form as a sphere pair (thesis §8.2: |c_i - c_j| - r_i - r_j - buffer). The sphere
model skips these pairs (:meth:`SphereModel.from_settings`).

d is the distance between the elements' **convex pieces** (:mod:`..convex`): a primitive
is its own piece, a convex mesh its hull, a non-convex mesh the hulls of groups of its own
triangles (the cuts of ``[[self_collision.pieces]]``, written by ``spheres fit``; without
them one hull). The pieces of an element contain every one of its triangles, so the piece
distance is never more than the distance between the surfaces. It is computed by a compiled
GJK (:mod:`..gjk`) that returns its lower bound, after a broad phase on bounding spheres
(an element or piece pair whose spheres are at least ``CUTOFF`` beyond the safety distance
apart gets that sphere distance, also a lower bound, and no GJK). Soundness: the margin
never exceeds the surfaces' distance minus the safety distance. A limit shared with every
mesh-based check here (coal's collision checks included): a mesh is a surface, so one
element wholly inside the other without their surfaces crossing is not seen; between two
such configurations the surfaces must cross.

Until issue 21 this rule called coal on the convex hulls, then on the BVH meshes where the
hulls came closer than the safety distance: 100-500 µs per mesh pair on the UR5.

The QP rows, one per element pair, from the closest points p_a, p_b and the unit normal n
from p_a to p_b (the line of the elements' centres when they touch):
d + n^T (J_b(p_b) - J_a(p_a)) dq >= exact_buffer, with J the position Jacobians of the
points (:mod:`..point_jacobians`, mimic joints included).
"""

from __future__ import annotations

import math
from collections.abc import Mapping, Sequence

import numpy as np

from modelctl.errors import ConfigError
from modelctl.kinematics.chain import Chain
from modelctl.model import RobotModel
from modelctl.safety import gjk, kernels
from modelctl.safety.convex import ElementPieces, element_pieces
from modelctl.safety.point_jacobians import PointJacobians
from modelctl.safety.rules.base import Rule
from modelctl.safety.settings import PieceSpec, SelfCollisionSettings
from modelctl.safety.spheres import body_names, neighbours
from modelctl.safety.state import SafetyState
from modelctl.safety.verdict import Status

#: subtracted from every distance (m), as the sphere pairs' margins are exact to rounding
TOLERANCE = 1e-5
#: GJK stops when its upper and lower bounds are this close (m); the lower one is used
GJK_TOLERANCE = 1e-7
#: element and piece pairs whose bounding spheres are this much beyond the safety distance
#: apart are not refined by GJK, and GJK stops once it proves a piece pair that far apart
#: (m): their margin is then a lower bound, not the distance
CUTOFF = 0.005


def joint_of_links(model: RobotModel) -> dict[str, int]:
    """The joint (body) that carries each link, links merged by fixed joints included."""
    out = {link: j for j, link in enumerate(body_names(model))}
    for f in model.pin.frames:
        out.setdefault(f.name, int(f.parentJoint))
    return out


def joint_frame_cuts(model: RobotModel, specs: Sequence[PieceSpec], where: str = ""
                     ) -> dict[str, tuple[tuple[tuple[float, ...], ...], float]]:
    """``[[self_collision.pieces]]`` entries (cuts in the frame of the element's link) as
    :func:`modelctl.safety.convex.element_pieces` takes them (the parent joint's frame)."""
    objs = {o.name: o for o in model.geometry.geometryObjects}
    out = {}
    for k, spec in enumerate(specs):
        obj = objs.get(spec.element)
        if obj is None:
            raise ConfigError(f"{where or model.urdf.path}: [[self_collision.pieces]] #{k + 1} "
                              f"names element '{spec.element}', which the URDF does not have; "
                              f"known: {', '.join(objs)} (or remove the entry)")
        link = spec.element.split("/", 1)[0]
        frame = model.pin.frames[model.pin.getFrameId(link)]
        R, t = np.array(frame.placement.rotation), np.array(frame.placement.translation)
        if int(frame.parentJoint) != int(obj.parentJoint):
            R, t = np.eye(3), np.zeros(3)
        cuts = []
        for g, nx, ny, nz, o in spec.cuts:
            n = R @ np.array([nx, ny, nz])
            cuts.append((float(g), *(float(v) for v in n), float(o + n @ t)))
        out[spec.element] = (tuple(cuts), spec.edge)
    return out


class ExactPairs(Rule):
    """Convex-piece distance - safety distance >= 0 for every element pair of the exact
    link pairs.

    ``pairs`` name links of the URDF; ``where`` (the configuration file) prefixes errors;
    ``cuts`` gives the stored cuts of mesh elements (name -> (cuts, edge), joint frame;
    :func:`modelctl.safety.convex.element_pieces`). ``pieces=False`` uses one hull per
    element (for measurements: faster to build, more false alarms on non-convex meshes).
    """

    name = "exact_pairs"
    status = Status.REJECTED_SELF_COLLISION

    def __init__(self, model: RobotModel, pairs: Sequence[tuple[str, str]], buffer: float,
                 where: str = "",
                 cuts: Mapping[str, tuple[Sequence[Sequence[float]], float]] | None = None,
                 pieces: bool = True) -> None:
        self.model = model
        self.buffer = float(buffer)
        where = f"{where or model.urdf.path}: [self_collision] exact"
        joints = joint_of_links(model)
        bodies = body_names(model)
        objs = model.geometry.geometryObjects
        geometry_pairs: list[tuple[int, int]] = []
        codes: list[str] = []
        owners: list[tuple[str, str]] = []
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
                    geometry_pairs.append((x, y))
                    codes.append(code)
                    owners.append((bodies[ja], bodies[jb]))
        self.body_pairs: tuple[tuple[str, str], ...] = tuple(dict.fromkeys(seen))
        used = {k for p in geometry_pairs for k in p}
        self.elements: dict[int, ElementPieces] = element_pieces(
            model, used, cuts if pieces else None, split_others=pieces)
        self.geometry_pairs = tuple(geometry_pairs)
        self.codes = tuple(codes)
        #: per element pair: its body pair, in the order ``pairs`` gave it
        self.element_body_pairs = tuple(owners)
        self.names = tuple(f"{objs[x].name} ~ {objs[y].name}" for x, y in geometry_pairs)
        self.rows = len(geometry_pairs)
        self._pack()
        n = self.rows
        #: per element pair: the normal a -> b (filled by :meth:`linearize`), the piece
        #: pairs that ran GJK at the last evaluation
        self.normals = np.zeros((n, 3))
        self.refined = np.zeros(n, dtype=np.int64)
        self._q = np.full(model.nv, np.nan)
        self._worst = -1
        self._jacobians = PointJacobians(model)
        self._Ja = np.zeros((3, model.nv))
        self._Jb = np.zeros((3, model.nv))
        self._n = np.zeros(3)
        self._ca = np.zeros(3)
        self._cb = np.zeros(3)
        self._chain: np.ndarray | None = None

    def _pack(self) -> None:
        """The pieces and pairs as the compiled kernel reads them (built once)."""
        order = list(self.elements)
        pieces, first = [], {}
        for k in order:
            first[k] = len(pieces)
            pieces.extend(self.elements[k].pieces)
        pair_pieces, rows = [], []
        for x, y in self.geometry_pairs:
            start = len(pair_pieces)
            for i in range(len(self.elements[x].pieces)):
                for k in range(len(self.elements[y].pieces)):
                    pair_pieces.append((first[x] + i, first[y] + k))
            ex, ey = self.elements[x], self.elements[y]
            rows.append((ex.joint, ex.centre, ex.reach, ey.joint, ey.centre, ey.reach, start,
                         len(pair_pieces)))
        tables = gjk.pack(pieces, pair_pieces, rows)
        self._pieces, self._vertices = tables["pieces"], tables["vertices"]
        self._adjacency, self._pairs = tables["adjacency"], tables["pairs"]
        self._elements = tables["elements"]
        self._warm = np.zeros((max(1, len(pair_pieces)), 3))
        self._last = np.full(max(1, len(pieces)), -1, dtype=np.int64)
        self._scratch = np.zeros((gjk.SCRATCH, 4))
        self._out = np.zeros((self.rows, 8))
        #: piece pairs per element pair
        self.piece_pairs = self._elements[:, 11] - self._elements[:, 10]

    @classmethod
    def from_settings(cls, model: RobotModel, settings: SelfCollisionSettings,
                      where: str = "") -> ExactPairs:
        """The rule of a ``[self_collision]`` section: its ``exact`` pairs, safety distance
        and ``[[self_collision.pieces]]`` cuts."""
        return cls(model, settings.exact, settings.exact_distance, where=where,
                   cuts=joint_frame_cuts(model, settings.pieces, where))

    # -- evaluation ---------------------------------------------------------------------
    def evaluate(self, q: np.ndarray, placements: np.ndarray) -> float:
        """Every element pair's distance bound and margin at ``q`` (joint placements
        given); returns the smallest margin."""
        self._q[:] = q
        if not self.rows:
            self._worst = -1
            return math.inf
        self._worst = gjk.pair_distances(placements, self._pieces, self._vertices,
                                         self._adjacency, self._pairs, self._elements,
                                         self._warm, self._last, self.buffer + TOLERANCE,
                                         self.buffer + CUTOFF, GJK_TOLERANCE, self._scratch,
                                         self._out, self.refined)
        return float(self._out[self._worst, 1])

    @property
    def distances(self) -> np.ndarray:
        """Per element pair: the distance bound of the last evaluation (m)."""
        return self._out[:, 0]

    @property
    def margins(self) -> np.ndarray:
        return self._out[:, 1]

    @property
    def witness_a(self) -> np.ndarray:
        """Per element pair: the closest point found on element a (world, m)."""
        return self._out[:, 2:5]

    @property
    def witness_b(self) -> np.ndarray:
        return self._out[:, 5:8]

    def _ensure(self, state: SafetyState) -> None:
        if not np.array_equal(self._q, state.q):
            self.evaluate(state.q, state.placements)

    def batch_margin(self, Q: np.ndarray) -> np.ndarray:
        """The rule's margin (N,) at configurations ``Q`` (N, nv) (for verification), in
        one compiled pass."""
        Q = np.ascontiguousarray(np.atleast_2d(Q), dtype=float)
        out = np.full(Q.shape[0], math.inf)
        if not self.rows:
            return out
        if self._chain is None:
            self._chain = kernels.pack_chain(Chain.from_model(self.model))
        gjk.batch_min(Q, self._chain, self._pieces, self._vertices, self._adjacency,
                      self._pairs, self._elements, self._last.copy(),
                      self.buffer + TOLERANCE, self.buffer + CUTOFF, GJK_TOLERANCE, out)
        return out

    # -- the Rule interface -------------------------------------------------------------
    def margin(self, state: SafetyState) -> float:
        return self.evaluate(state.q, state.placements)

    def detail(self, state: SafetyState) -> str:
        self._ensure(state)
        k = self._worst
        if k < 0:
            return ""
        return (f"{self.names[k]} ({self.codes[k]}): distance {self.distances[k]:.4f} m "
                f"(convex pieces), safety distance {self.buffer:.4f} m")

    def pair(self, state: SafetyState) -> str | None:
        self._ensure(state)
        return self.codes[self._worst] if self._worst >= 0 else None

    def _normal(self, k: int, placements: np.ndarray) -> None:
        """The unit normal of element pair k from a to b into ``self._n``."""
        n = self._n
        np.subtract(self.witness_b[k], self.witness_a[k], out=n)
        length = math.sqrt(n[0] * n[0] + n[1] * n[1] + n[2] * n[2])
        if self.distances[k] > 0.0 and length > 1e-9:
            n /= length
            return
        # touching or penetrating: along the line of the elements' centres
        row = self._elements[k]
        for col, out in ((0, self._ca), (5, self._cb)):
            H = placements[int(row[col])]
            out[:] = H[:9].reshape(3, 3) @ row[col + 1:col + 4] + H[9:12]
        np.subtract(self._cb, self._ca, out=n)
        length = math.sqrt(n[0] * n[0] + n[1] * n[1] + n[2] * n[2])
        if length > 1e-12:
            n /= length
        else:
            n[:] = (0.0, 0.0, 1.0)

    def linearize(self, state: SafetyState, G: np.ndarray, h: np.ndarray, tighten: float
                  ) -> None:
        # margin_k + n^T (J_b(p_b) - J_a(p_a)) dq >= tighten
        #   <=>  n^T (J_a(p_a) - J_b(p_b)) dq <= margin_k - tighten
        if not self.rows:
            return
        self._ensure(state)
        self._jacobians.update(state.q)
        for k, (x, y) in enumerate(self.geometry_pairs):
            self._normal(k, state.placements)
            self.normals[k] = self._n
            self._jacobians.point(self.elements[x].joint, self.witness_a[k], self._Ja)
            self._jacobians.point(self.elements[y].joint, self.witness_b[k], self._Jb)
            np.subtract(self._Ja, self._Jb, out=self._Ja)
            np.matmul(self._n, self._Ja, out=G[k])
            h[k] = self.margins[k] - tighten
