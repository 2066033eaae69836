"""Per link pair verdicts of a self-collision model on sampled configurations, compiled.

``spheres fit`` judges every sphere model it tries on the same samples (:mod:`.refine`),
and chooses which link pairs to check on their convex pieces instead: both need, per
configuration and per link pair, whether the model rejects it, not only the smallest
margin (:meth:`SphereModel.batch_min`). Done with numpy, a 10,000-sample judgement of
the Panda's 900 sphere pairs took 0.3 s; here it is one compiled pass.
"""

from __future__ import annotations

import math

import numpy as np
from numba import njit

from modelctl.kinematics.chain import Chain
from modelctl.model import RobotModel
from modelctl.safety import gjk, kernels
from modelctl.safety.spheres import SphereModel


def sphere_overlaps(model: RobotModel, spheres: SphereModel, Q: np.ndarray) -> np.ndarray:
    """(N, B) bool: whether any checked sphere pair of body pair b overlaps (margin < 0)
    at configuration n; columns follow ``spheres.body_pairs``."""
    Q = np.ascontiguousarray(np.atleast_2d(Q), dtype=float)
    out = np.zeros((Q.shape[0], len(spheres.body_pairs)), dtype=np.bool_)
    if len(spheres.pair_i):
        _overlaps(Q, kernels.pack_chain(Chain.from_model(model)),
                  np.asarray(spheres.joints, dtype=np.int64),
                  np.ascontiguousarray(spheres.local, dtype=float),
                  np.asarray(spheres.pair_i, dtype=np.int64),
                  np.asarray(spheres.pair_j, dtype=np.int64),
                  np.ascontiguousarray(spheres.pair_limit, dtype=float),
                  np.asarray(spheres.pair_code, dtype=np.int64), out)
    return out


@njit(cache=True, nogil=True)
def _overlaps(Q, chain, joints, local, pi, pj, limit, code, out):  # pragma: no cover
    H = np.zeros((chain.shape[0], 12))
    C = np.empty((joints.shape[0], 3))
    for n in range(Q.shape[0]):
        kernels.forward(Q[n], chain, H)
        for s in range(joints.shape[0]):
            j = joints[s]
            x0, x1, x2 = local[s, 0], local[s, 1], local[s, 2]
            C[s, 0] = H[j, 0] * x0 + H[j, 1] * x1 + H[j, 2] * x2 + H[j, 9]
            C[s, 1] = H[j, 3] * x0 + H[j, 4] * x1 + H[j, 5] * x2 + H[j, 10]
            C[s, 2] = H[j, 6] * x0 + H[j, 7] * x1 + H[j, 8] * x2 + H[j, 11]
        for p in range(pi.shape[0]):
            if out[n, code[p]]:
                continue
            a, b = pi[p], pj[p]
            d0, d1, d2 = C[a, 0] - C[b, 0], C[a, 1] - C[b, 1], C[a, 2] - C[b, 2]
            if d0 * d0 + d1 * d1 + d2 * d2 < limit[p] * limit[p]:
                out[n, code[p]] = True


def exact_margins(rule: object, Q: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """(margins (N, E), GJK iterations (E,)) of an :class:`~.rules.exact_pairs.ExactPairs` rule:
    every element pair's margin at every configuration, and per element pair the piece
    pairs that ran GJK, on average over the configurations (the guard's work per check)."""
    from modelctl.safety.rules.exact_pairs import CUTOFF, GJK_TOLERANCE, TOLERANCE, ExactPairs

    assert isinstance(rule, ExactPairs)
    Q = np.ascontiguousarray(np.atleast_2d(Q), dtype=float)
    margins = np.full((Q.shape[0], rule.rows), math.inf)
    calls = np.zeros(max(1, rule.rows), dtype=np.int64)
    if rule.rows:
        _exact(Q, kernels.pack_chain(Chain.from_model(rule.model)), rule._pieces,
               rule._vertices, rule._adjacency, rule._pairs, rule._elements,
               rule._last.copy(), rule.buffer + TOLERANCE, rule.buffer + CUTOFF,
               GJK_TOLERANCE, margins, calls)
    return margins, calls[:rule.rows] / max(1, Q.shape[0])


@njit(cache=True, nogil=True)
def _exact(Q, chain, pieces, vertices, adjacency, pairs, elements, last, limit, cutoff, tol,
           margins, calls):  # pragma: no cover - compiled
    H = np.zeros((chain.shape[0], 12))
    ne = elements.shape[0]
    out = np.empty((ne, 8))
    refined = np.empty(ne, dtype=np.int64)
    warm = np.zeros((max(1, pairs.shape[0]), 3))
    scratch = np.zeros((gjk.SCRATCH, 4))
    for n in range(Q.shape[0]):
        kernels.forward(Q[n], chain, H)
        gjk.pair_distances(H, pieces, vertices, adjacency, pairs, elements, warm, last, limit,
                           cutoff, tol, scratch, out, refined)
        for e in range(ne):
            margins[n, e] = out[e, 1]
            calls[e] += refined[e]
