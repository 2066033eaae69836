"""The sphere model of self-collision (thesis §8.2, the skeleton algorithm).

Spheres are fixed in the frames of the joints that move them; their world centres come
from the joint placements, of one configuration (Pinocchio) or of a batch (the numpy
:class:`~modelctl.kinematics.chain.Chain`). Two spheres i, j collide when the distance
between their centres is below r_i + r_j + buffer (the thesis prints |r_i - r_j|, see
docs/thesis-errata.md), so the signed margin of a pair is |c_i - c_j| - r_i - r_j - buffer
and the model's margin is the smallest over all checked pairs. Every pair of spheres on
two different, non-neighbouring bodies is checked (the thesis checked base-a3 and
base-a4 only), except body pairs the configuration says to ignore and sphere pairs proven
never to overlap within the joint limits (:mod:`.pruning`).

:meth:`SphereModel.from_settings` builds the model from the ``[self_collision]`` section:
each entry covers one URDF collision primitive (:mod:`.covering`) or lists explicit centres.
"""

from __future__ import annotations

from dataclasses import dataclass, replace
from pathlib import Path

import numpy as np

from modelctl.errors import ConfigError
from modelctl.kinematics.chain import Chain
from modelctl.model import RobotModel
from modelctl.safety import kernels
from modelctl.safety.covering import cover
from modelctl.safety.geometry import find_primitive
from modelctl.safety.proof_cache import ProofCache
from modelctl.safety.pruning import far_pairs
from modelctl.safety.settings import SelfCollisionSettings

#: configurations per pass of the batch evaluation (keeps temporaries in cache)
CHUNK = 1024


def body_names(model: RobotModel) -> tuple[str, ...]:
    """A link name for each joint index: the root link for 0, else the joint's child link."""
    child = {j.name: j.child for j in model.urdf.joints}
    return (model.urdf.root_link, *(child[model.pin.names[j]] for j in range(1, model.pin.njoints)))


def neighbours(model: RobotModel, a: int, b: int) -> bool:
    parents = model.pin.parents
    return a == b or parents[b] == a or parents[a] == b


@dataclass(frozen=True, eq=False)
class SphereModel:
    """Spheres (S) and the pairs (P) between them that are checked."""

    names: tuple[str, ...]            # per sphere: "group[k]"
    links: tuple[str, ...]            # per sphere: the link it covers
    joints: np.ndarray                # (S,) parent joint of each sphere
    local: np.ndarray                 # (S, 3) centre in the parent joint's frame
    radii: np.ndarray                 # (S,)
    buffer: float
    pair_i: np.ndarray                # (P,)
    pair_j: np.ndarray                # (P,)
    pair_limit: np.ndarray            # (P,) r_i + r_j + buffer
    pair_code: np.ndarray             # (P,) index into body_pairs
    body_pairs: tuple[tuple[str, str], ...]
    #: per sphere: whether its body moves (is not fixed to the world)
    moving: np.ndarray
    #: (joint, first sphere, end) slices of spheres grouped by joint, for the FK
    _slices: tuple[tuple[int, int, int], ...]
    #: (P, S) matrix with +1 at (k, pair_i[k]) and -1 at (k, pair_j[k]): D @ C gives every
    #: pair's centre difference in one matrix product
    difference: np.ndarray
    #: (P, 4 nj): D times the (S, 4 nj) matrix that holds each sphere's homogeneous local
    #: centre in the 4 columns of its joint; with the joints' 3x4 placements stacked as
    #: Ht (4 nj, 3), every pair difference is pair_select @ Ht
    pair_select: np.ndarray
    #: every sphere pair on non-neighbouring, non-ignored bodies (i, j, body pair code),
    #: the proven-far ones (:mod:`.pruning`) included: see :meth:`unpruned`
    candidates: tuple[np.ndarray, np.ndarray, np.ndarray] | None = None

    @property
    def candidate_pairs(self) -> int:
        """Sphere pairs before the proven-far ones were left out."""
        return len(self.pair_i) if self.candidates is None else len(self.candidates[0])

    def unpruned(self) -> SphereModel:
        """The same spheres with every candidate pair checked (for verification: the
        pruned model must give the same verdicts, and distances are compared pair by pair
        against the geometry only on the full model)."""
        if self.candidates is None:
            return self
        pi, pj, code = self.candidates
        n_joints = self.pair_select.shape[1] // 4
        return replace(self, **_pair_arrays(n_joints, self.joints, self.local, self.radii,
                                            self.buffer, pi, pj, code), candidates=None)

    @property
    def size(self) -> int:
        return len(self.names)

    @classmethod
    def from_settings(cls, model: RobotModel, settings: SelfCollisionSettings,
                      path: Path | None = None, prune: bool = True,
                      cache: ProofCache | None = None) -> SphereModel:
        """The model of a ``[self_collision]`` section; sphere pairs proven never to overlap
        within the joint limits are left out (:mod:`.pruning`; :meth:`unpruned` has them),
        unless ``prune`` is False (the same verdicts: ``spheres fit`` judges many candidate
        models on samples and proves only the one it writes); ``cache`` keeps the proof
        across runs (:mod:`.proof_cache`)."""
        where0 = f"{path or model.urdf.path}: [[self_collision.spheres]]"
        joint_of_link = {}
        for j, link in enumerate(body_names(model)):
            joint_of_link[link] = j
        for f in model.pin.frames:  # links merged into a joint by fixed joints
            joint_of_link.setdefault(f.name, int(f.parentJoint))
        rows: list[tuple[str, str, int, np.ndarray, float]] = []
        for k, spec in enumerate(settings.spheres):
            where = f"{where0} #{k + 1} ({spec.name})"
            if spec.geometry is not None:
                prim = find_primitive(model, spec.geometry, where)
                centres, radius = cover(prim, spec.radius, settings.clearance, spec.single,
                                        where)
                link, joint = prim.link, prim.joint
            else:
                assert spec.link is not None and (spec.radius is not None or spec.radii)
                if spec.link not in joint_of_link:
                    raise ConfigError(f"{where}: {model.urdf.path} has no link '{spec.link}'; "
                                      "correct the link name (or re-run modelctl spheres fit)")
                link, joint = spec.link, joint_of_link[spec.link]
                # centres are given in the link's frame; a link merged into its parent's
                # body by a fixed joint sits at a placement in the joint frame
                frame = model.pin.frames[model.pin.getFrameId(spec.link)]
                M = frame.placement if int(frame.parentJoint) == joint else None
                centres = np.array(spec.centres, dtype=float)
                if M is not None:
                    centres = centres @ np.array(M.rotation).T + np.array(M.translation)
                radius = spec.radius if spec.radius is not None else 0.0
            per = spec.radii if spec.link is not None and spec.radii else None
            for i, c in enumerate(centres):
                rows.append((f"{spec.name}[{i}]", link, joint, c, per[i] if per else radius))
        rows.sort(key=lambda r: r[2])  # group by joint for contiguous slices (stable)
        joints = np.array([r[2] for r in rows], dtype=int)
        bodies = body_names(model)
        ignore = set()      # ignored pairs, and the exact pairs (checked on their geometry)
        for key, pairs in (("ignore", settings.ignore), ("exact", settings.exact)):
            for a, b in pairs:
                for name in (a, b):
                    if name not in joint_of_link:
                        raise ConfigError(f"{path or model.urdf.path}: [self_collision] {key} "
                                          f"names link '{name}', which the URDF does not have;"
                                          " correct the name or remove the pair")
                ignore.add(frozenset((joint_of_link[a], joint_of_link[b])))
        pair_i, pair_j, code = [], [], []
        body_pairs: list[tuple[int, int]] = []
        for i in range(len(rows)):
            for j in range(i + 1, len(rows)):
                a, b = int(joints[i]), int(joints[j])
                if neighbours(model, a, b) or frozenset((a, b)) in ignore:
                    continue
                key = (min(a, b), max(a, b))
                if key not in body_pairs:
                    body_pairs.append(key)
                pair_i.append(i)
                pair_j.append(j)
                code.append(body_pairs.index(key))
        radii = np.array([r[4] for r in rows])
        pi, pj = np.array(pair_i, dtype=int), np.array(pair_j, dtype=int)
        codes = np.array(code, dtype=int)
        local = np.array([r[3] for r in rows]).reshape(-1, 3)
        candidates = None
        if len(pi) and prune:
            far, _ = far_pairs(Chain.from_model(model), model.lower, model.upper, joints,
                               local, pi, pj, radii[pi] + radii[pj] + settings.buffer,
                               cache=cache)
            if far.any():
                for arr in (pi, pj, codes):
                    arr.setflags(write=False)
                candidates = (pi, pj, codes)
                # body_pairs keeps every candidate body pair (verification judges them all)
                pi, pj, codes = pi[~far], pj[~far], codes[~far]
        slices = []
        for j in sorted(set(joints.tolist())):
            idx = np.flatnonzero(joints == j)
            slices.append((int(j), int(idx[0]), int(idx[-1]) + 1))
        arrays = dict(joints=joints, local=local, radii=radii, moving=joints != 0)
        for arr in arrays.values():
            arr.setflags(write=False)
        return cls(names=tuple(r[0] for r in rows), links=tuple(r[1] for r in rows),
                   buffer=settings.buffer,
                   body_pairs=tuple((bodies[a], bodies[b]) for a, b in body_pairs),
                   _slices=tuple(slices), candidates=candidates,
                   **_pair_arrays(model.pin.njoints, joints, local, radii, settings.buffer, pi, pj,
                                   codes),
                   **arrays)

    # -- evaluation ------------------------------------------------------------------
    def world_centres(self, R: np.ndarray, p: np.ndarray, out: np.ndarray | None = None
                      ) -> np.ndarray:
        """Sphere centres (N, S, 3) from joint placements R (N, nj, 3, 3), p (N, nj, 3)."""
        n = R.shape[0]
        if out is None:
            out = np.empty((n, self.size, 3))
        for joint, start, stop in self._slices:
            rotated = R[:, joint].reshape(3 * n, 3) @ self.local[start:stop].T   # (3N, k)
            out[:, start:stop] = p[:, joint, None, :] + rotated.reshape(n, 3, -1).transpose(
                0, 2, 1)
        return out

    def pair_margins(self, centres: np.ndarray) -> np.ndarray:
        """Signed margins (..., P) of every checked pair: |c_i - c_j| - r_i - r_j - buffer."""
        d = centres[..., self.pair_i, :] - centres[..., self.pair_j, :]
        return np.sqrt(np.einsum("...k,...k->...", d, d)) - self.pair_limit

    def describe(self, pair: int) -> str:
        """"link_a/name[k] ~ link_b/name[m]" for messages."""
        i, j = int(self.pair_i[pair]), int(self.pair_j[pair])
        return f"{self.names[i]} ~ {self.names[j]}"

    def code(self, pair: int) -> str:
        """The body pair of a sphere pair, e.g. "base_link-link3" (the thesis's code)."""
        a, b = self.body_pairs[int(self.pair_code[pair])]
        return f"{a}-{b}"

    def batch_min(self, chain: Chain, q: np.ndarray, dtype: type = np.float64,
                  pairs: bool = True) -> tuple[np.ndarray, np.ndarray | None]:
        """Smallest pair margin (N,) and the pair giving it (N,) of configurations q (N, nv).

        In float64 (the default) compiled (:func:`.kernels.batch_min`): the chain's forward
        kinematics, the sphere centres and every pair margin for blocks of configurations
        in component-major layout, so that the loops over configurations vectorise;
        ``pairs`` then costs nothing (with ``pairs=False`` the pair is None).
        ``dtype=np.float32`` does the sphere part in single precision with numpy in chunks
        that stay in cache (about 1e-7 m of error; the kinematics stay in double
        precision).
        """
        q = np.atleast_2d(np.asarray(q, dtype=float))
        if dtype == np.float64:
            best = np.empty(q.shape[0])
            which = np.empty(q.shape[0], dtype=np.int64)
            kernels.batch_min(np.ascontiguousarray(q), kernels.pack_chain(chain),
                              kernels.pack_points(self.joints, self.local),
                              kernels.pack_pairs(self.pair_i, self.pair_j, self.pair_limit),
                              best, which)
            return best, (which if pairs else None)
        return self._batch_min_numpy(chain, q, dtype, pairs)

    def _batch_min_numpy(self, chain: Chain, q: np.ndarray, dtype: type, pairs: bool
                         ) -> tuple[np.ndarray, np.ndarray | None]:
        """:meth:`batch_min` with numpy: the chain's forward kinematics in component-major
        layout (:meth:`Chain.stacked_into`) gives the stacked placements Ht (4 nj, 3 n),
        and every pair difference of a chunk is then one matrix product
        ``pair_select @ Ht``."""
        n, nj = q.shape[0], chain.njoints
        best = np.empty(n)
        which = np.empty(n, dtype=int) if pairs else None
        select = self.pair_select.astype(dtype, copy=False)
        limit = self.pair_limit.astype(dtype)[:, None]
        buffer = np.empty((nj, 4, 3, min(n, CHUNK)))
        for start in range(0, n, CHUNK):
            stop = min(n, start + CHUNK)
            k = stop - start
            H = buffer if k == buffer.shape[-1] else np.empty((nj, 4, 3, k))
            chain.stacked_into(q[start:stop], H)
            Ht = H.reshape(4 * nj, 3 * k).astype(dtype, copy=False)
            diff = (select @ Ht).reshape(-1, 3, k)
            m = np.einsum("pcn,pcn->pn", diff, diff)
            np.sqrt(m, out=m)
            m -= limit
            if which is None:
                best[start:stop] = m.min(axis=0)
            else:
                which[start:stop] = np.argmin(m, axis=0)
                best[start:stop] = m[which[start:stop], np.arange(k)]
        return best, which


def _pair_arrays(n_joints: int, joints: np.ndarray, local: np.ndarray, radii: np.ndarray,
                 buffer: float, pi: np.ndarray, pj: np.ndarray, codes: np.ndarray
                 ) -> dict[str, np.ndarray]:
    """The pair fields of a :class:`SphereModel` (read-only) for the pairs (pi, pj) of a
    model with ``n_joints`` joints (the world included)."""
    difference = np.zeros((len(pi), len(joints)))
    difference[np.arange(len(pi)), pi] = 1.0
    difference[np.arange(len(pi)), pj] = -1.0
    select = np.zeros((len(joints), 4 * n_joints))
    for k, (j, c) in enumerate(zip(joints, local, strict=True)):
        select[k, 4 * j: 4 * j + 4] = np.append(c, 1.0)
    out = dict(pair_i=pi, pair_j=pj, pair_limit=radii[pi] + radii[pj] + buffer,
               pair_code=codes, difference=difference, pair_select=difference @ select)
    for arr in out.values():
        arr.setflags(write=False)
    return out
