"""Which link pairs the sphere model should ignore: an allowed-collision matrix from samples.

As MoveIt's setup assistant builds its allowed-collision matrix, configurations are drawn
uniformly inside the joint limits and every pair of bodies is checked with coal on the
exact collision geometry (meshes included):

- ``adjacent``: bodies joined by one joint (they touch at the joint; the sphere model
  never checks them);
- ``always``: in collision in every sample (a pair that can never be apart would make the
  guard refuse every command; such pairs go into ``ignore``);
- ``never``: apart in every sample (MoveIt disables these; here they are proposed only as
  commented entries, since "never in N samples" is evidence, not proof);
- ``sometimes``: the pairs the guard is for.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
import pinocchio as pin

from modelctl.model import RobotModel
from modelctl.safety.spheres import body_names, neighbours


@dataclass(frozen=True)
class PairEvidence:
    a: str
    b: str
    kind: str               # "adjacent", "always", "never", "sometimes" (or "exact": set
    #                         by `spheres fit` for pairs the spheres cannot tell apart)
    collisions: int         # samples in which the pair's geometry intersects
    samples: int


@dataclass(frozen=True)
class PairSamples:
    """Exact collisions of every non-adjacent body pair at sampled configurations."""

    q: np.ndarray                           # (N, nv)
    pairs: tuple[tuple[str, str], ...]      # body names (K,)
    hits: np.ndarray                        # (N, K) geometry of the pair intersects
    adjacent: tuple[tuple[str, str], ...]


def sample_collisions(model: RobotModel, samples: int, seed: int = 0) -> PairSamples:
    """coal on the exact geometry of every pair of bodies, at ``samples`` configurations."""
    bodies = body_names(model)
    geometry = model.geometry.copy()
    geometry.removeAllCollisionPairs()
    objs = geometry.geometryObjects
    body_pairs: dict[tuple[int, int], list[int]] = {}
    adjacent: set[tuple[int, int]] = set()
    for a in range(len(objs)):
        for b in range(a + 1, len(objs)):
            ja, jb = int(objs[a].parentJoint), int(objs[b].parentJoint)
            if ja == jb:
                continue
            key = (min(ja, jb), max(ja, jb))
            if neighbours(model, *key):
                adjacent.add(key)
                continue
            body_pairs.setdefault(key, []).append(len(geometry.collisionPairs))
            geometry.addCollisionPair(pin.CollisionPair(a, b))
    keys = sorted(body_pairs)
    data = model.pin.createData()
    gdata = pin.GeometryData(geometry)
    for request in gdata.collisionRequests:
        request.enable_contact = True      # see verify.ExactGeometry: the boolean path errs
    q = model.sample(np.random.default_rng(seed), samples)
    hits = np.zeros((samples, len(keys)), dtype=bool)
    flags = np.zeros(len(geometry.collisionPairs), dtype=bool)
    qp = pin.neutral(model.pin)
    for n, qn in enumerate(q):
        pin.computeCollisions(model.pin, data, geometry, gdata, model.to_pinocchio(qn, qp),
                              False)
        flags[:] = [r.isCollision() for r in gdata.collisionResults]
        for k, key in enumerate(keys):
            hits[n, k] = flags[body_pairs[key]].any()
    return PairSamples(q, tuple((bodies[a], bodies[b]) for a, b in keys), hits,
                       tuple((bodies[a], bodies[b]) for a, b in sorted(adjacent)))


def classify(samples: PairSamples) -> tuple[PairEvidence, ...]:
    """The evidence for every pair of bodies that carry collision geometry."""
    n = samples.q.shape[0]
    out = [PairEvidence(a, b, "adjacent", 0, n) for a, b in samples.adjacent]
    for k, (a, b) in enumerate(samples.pairs):
        c = int(samples.hits[:, k].sum())
        kind = "always" if c == n else "never" if c == 0 else "sometimes"
        out.append(PairEvidence(a, b, kind, c, n))
    return tuple(out)


def propose_ignores(model: RobotModel, samples: int, seed: int = 0) -> tuple[PairEvidence, ...]:
    """:func:`classify` of :func:`sample_collisions`."""
    return classify(sample_collisions(model, samples, seed))
