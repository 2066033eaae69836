"""Sphere pairs that can never touch within the joint limits, proven and left out.

Every pair of spheres on two non-neighbouring bodies is a candidate (:mod:`.spheres`), but
most of them can never come close: a sphere of the base and one of the forearm's far end,
say. Each pair costs the guard a distance per check and the batch check a distance per
configuration, so a pair that provably never overlaps anywhere in the joint box is dropped.
Dropping it changes no verdict: its margin is positive at every configuration inside the
limits, and a configuration outside them is refused by the joint-limit rule.

The proof is a branch and bound over the joints between the two spheres' bodies. Both
centres are expressed in the frame of the bodies' common ancestor, walking from each
sphere's joint up the tree. Over a box of joint values (midpoint m, half-width w per
joint), the set of positions a centre can take is enclosed in a ball:

- a revolute joint turning by m + d with |d| <= w moves a point at distance rho from its
  axis by the chord 2 rho sin(|d| / 2), so the ball (x, r) becomes
  (Rot(m) x, r + 2 rho_x sin(min(w, pi) / 2)) (any point y of the ball is at most r from x,
  and rotations preserve distance);
- a prismatic joint: (x + m a, r + w);
- the joint's fixed placement in its parent moves the ball rigidly.

The pair's margin over the box is then at least |x_i - x_j| - R_i - R_j - (r_i + r_j +
buffer), and is exactly |x_i - x_j| - (r_i + r_j + buffer) at the box's midpoint. A box
whose bound is positive is proven; a box whose midpoint margin is not positive proves that
the pair can overlap (it is kept); any other box is split in two along the joint that
widens the balls most. A pair is dropped only when every box is proven within the box
budget; an undecided pair is kept. Mimic joints follow their leader's interval (scaled
and offset); a revolute joint's interval wider than a turn is one turn; a pair that depends
on an unbounded prismatic joint is kept.

The result depends only on the kinematic tree, the joint limits and the spheres, so it is
computed once per sphere pair and memoised in the process, pair by pair (tests and tools
build the same model many times, and ``spheres fit`` many models that share most pairs).
"""

from __future__ import annotations

import contextlib
import hashlib
import math

import numpy as np
from numba import njit

from modelctl.kinematics.chain import Chain
from modelctl.safety import kernels
from modelctl.safety.proof_cache import ProofCache, digest, source_digest

#: boxes one pair may take before it is kept as undecided
MAX_BOXES = 5_000
#: depth of the branch-and-bound stack (boxes pending at once)
MAX_STACK = 512

#: per kinematic tree and joint box: every pair proven so far, keyed by its two centres
#: (joint, position) and contact distance
_memo: dict[bytes, dict[bytes, tuple[bool, int]]] = {}


def joint_intervals(lower: np.ndarray, upper: np.ndarray, table: np.ndarray
                    ) -> tuple[np.ndarray, np.ndarray]:
    """Per coordinate of q, the interval the branch and bound splits (lower, upper);
    unbounded coordinates of revolute joints become one turn, of prismatic ones stay inf."""
    lo, hi = np.array(lower, dtype=float), np.array(upper, dtype=float)
    for j in range(1, table.shape[0]):
        v = int(table[j, 16])
        if table[j, 17] < 0.5 and not (np.isfinite(lo[v]) and np.isfinite(hi[v])
                                       and hi[v] - lo[v] < 2 * np.pi):
            lo[v], hi[v] = -np.pi, np.pi
    return lo, hi


def far_pairs(chain: Chain, lower: np.ndarray, upper: np.ndarray, joints: np.ndarray,
              local: np.ndarray, pair_i: np.ndarray, pair_j: np.ndarray,
              limit: np.ndarray, max_boxes: int = MAX_BOXES, cache: ProofCache | None = None
              ) -> tuple[np.ndarray, np.ndarray]:
    """(proven, boxes): per pair, whether it provably never overlaps inside the limits
    (|c_i - c_j| > limit everywhere), and the boxes its proof (or refutation) took. With a
    ``cache`` (:mod:`.proof_cache`) the pairs proven for this tree in earlier runs are read
    back (one entry per tree, joint intervals and this module's source) and new ones added."""
    table = kernels.pack_chain(chain)
    lo, hi = joint_intervals(lower, upper, table)
    tree = hashlib.sha1(b"".join(np.ascontiguousarray(a, dtype=float).tobytes()
                                 for a in (table, lo, hi)) + str(max_boxes).encode()).digest()
    known = _memo.setdefault(tree, {})
    key = digest(source_digest(__file__), tree) if cache is not None else ""
    on_disk: set[bytes] = set()
    if cache is not None:
        stored = cache.load("pruning", key)
        if isinstance(stored, dict):
            for k, v in stored.items():
                with contextlib.suppress(TypeError, ValueError):
                    known.setdefault(bytes.fromhex(k), (bool(v[0]), int(v[1])))
                    on_disk.add(bytes.fromhex(k))
    joints = np.asarray(joints, dtype=np.int64)
    local = np.ascontiguousarray(local, dtype=float)
    pair_i, pair_j = np.asarray(pair_i, dtype=np.int64), np.asarray(pair_j, dtype=np.int64)
    limit = np.asarray(limit, dtype=float)
    # a pair is the same problem whichever model it comes from: its two centres and limit
    rows = np.column_stack([joints[pair_i], local[pair_i], joints[pair_j], local[pair_j],
                            limit]) if len(pair_i) else np.zeros((0, 9))
    keys = [r.tobytes() for r in np.ascontiguousarray(rows)]
    todo = np.array([k not in known for k in keys], dtype=bool)
    if todo.any():
        idx = np.flatnonzero(todo)
        proven = np.zeros(idx.size, dtype=np.bool_)
        boxes = np.zeros(idx.size, dtype=np.int64)
        _prove_all(table, lo, hi, joints, local, pair_i[idx], pair_j[idx], limit[idx],
                   max_boxes, proven, boxes)
        for k, p, b in zip(idx, proven, boxes, strict=True):
            known[keys[k]] = (bool(p), int(b))
    if cache is not None and not on_disk.issuperset(keys):    # proven here or in-process
        cache.store("pruning", key, {k.hex(): list(v) for k, v in known.items()})
    proven = np.array([known[k][0] for k in keys], dtype=np.bool_)
    boxes = np.array([known[k][1] for k in keys], dtype=np.int64)
    proven.setflags(write=False)
    boxes.setflags(write=False)
    return proven, boxes


@njit(cache=True)
def _depth(table, j):  # pragma: no cover - compiled
    d = 0
    while j > 0:
        j = int(table[j, 15])
        d += 1
    return d


@njit(cache=True)
def _common_ancestor(table, a, b):  # pragma: no cover - compiled
    da, db = _depth(table, a), _depth(table, b)
    while da > db:
        a, da = int(table[a, 15]), da - 1
    while db > da:
        b, db = int(table[b, 15]), db - 1
    while a != b:
        a, b = int(table[a, 15]), int(table[b, 15])
    return a


@njit(cache=True)
def _ball(table, j, stop, x0, lo, hi, x, contrib):  # pragma: no cover - compiled
    """The ball (x, returned radius) of the point x0 of joint j's frame, in the frame of
    joint ``stop`` (an ancestor), over the box lo..hi; adds each coordinate's widening to
    ``contrib``. Returns -1 if an unbounded prismatic interval makes it unbounded."""
    x[0], x[1], x[2] = x0[0], x0[1], x0[2]
    r = 0.0
    while j != stop:
        v = int(table[j, 16])
        s, o = table[j, 18], table[j, 19]
        a, b = s * lo[v] + o, s * hi[v] + o
        if a > b:
            a, b = b, a
        m, w = 0.5 * (a + b), 0.5 * (b - a)
        ux, uy, uz = table[j, 12], table[j, 13], table[j, 14]
        if table[j, 17] > 0.5:                      # prismatic: slide by m, widen by w
            if not (math.isfinite(m) and math.isfinite(w)):
                return -1.0
            x[0] += m * ux
            x[1] += m * uy
            x[2] += m * uz
            r += w
            contrib[v] += w
        else:                                       # revolute: Rodrigues by m
            dot = ux * x[0] + uy * x[1] + uz * x[2]
            px, py, pz = x[0] - dot * ux, x[1] - dot * uy, x[2] - dot * uz
            rho = math.sqrt(px * px + py * py + pz * pz)
            grow = 2.0 * rho * math.sin(0.5 * min(w, math.pi))
            r += grow
            contrib[v] += grow
            c, sn = math.cos(m), math.sin(m)
            cx, cy, cz = uy * x[2] - uz * x[1], uz * x[0] - ux * x[2], ux * x[1] - uy * x[0]
            x[0] = x[0] * c + cx * sn + ux * dot * (1.0 - c)
            x[1] = x[1] * c + cy * sn + uy * dot * (1.0 - c)
            x[2] = x[2] * c + cz * sn + uz * dot * (1.0 - c)
        # the joint's placement in its parent: x <- R x + t
        y0 = table[j, 0] * x[0] + table[j, 1] * x[1] + table[j, 2] * x[2] + table[j, 9]
        y1 = table[j, 3] * x[0] + table[j, 4] * x[1] + table[j, 5] * x[2] + table[j, 10]
        y2 = table[j, 6] * x[0] + table[j, 7] * x[1] + table[j, 8] * x[2] + table[j, 11]
        x[0], x[1], x[2] = y0, y1, y2
        j = int(table[j, 15])
    return r


@njit(cache=True)
def _prove(table, lo0, hi0, ja, xa, jb, xb, limit, max_boxes):  # pragma: no cover
    """(proven, boxes) for one pair: see the module docstring."""
    c = _common_ancestor(table, ja, jb)
    nv = lo0.shape[0]
    stack_lo = np.empty((MAX_STACK, nv))
    stack_hi = np.empty((MAX_STACK, nv))
    stack_lo[0, :] = lo0
    stack_hi[0, :] = hi0
    top = 1
    pa, pb = np.empty(3), np.empty(3)
    contrib = np.empty(nv)
    boxes = 0
    while top > 0:
        top -= 1
        lo, hi = stack_lo[top].copy(), stack_hi[top].copy()
        boxes += 1
        if boxes > max_boxes:
            return False, boxes
        contrib[:] = 0.0
        ra = _ball(table, ja, c, xa, lo, hi, pa, contrib)
        rb = _ball(table, jb, c, xb, lo, hi, pb, contrib)
        if ra < 0.0 or rb < 0.0:
            return False, boxes
        dx, dy, dz = pa[0] - pb[0], pa[1] - pb[1], pa[2] - pb[2]
        mid = math.sqrt(dx * dx + dy * dy + dz * dz) - limit
        if mid <= 0.0:
            return False, boxes                     # the midpoint overlaps: keep the pair
        if mid - ra - rb > 0.0:
            continue                                # the whole box is proven
        if top + 2 > MAX_STACK:
            return False, boxes
        v = int(np.argmax(contrib))
        half = 0.5 * (lo[v] + hi[v])
        stack_lo[top, :] = lo
        stack_hi[top, :] = hi
        stack_hi[top, v] = half
        stack_lo[top + 1, :] = lo
        stack_hi[top + 1, :] = hi
        stack_lo[top + 1, v] = half
        top += 2
    return True, boxes


@njit(cache=True)
def _prove_all(table, lo, hi, joints, local, pair_i, pair_j, limit, max_boxes, proven,
               boxes):  # pragma: no cover - compiled
    for p in range(pair_i.shape[0]):
        i, k = pair_i[p], pair_j[p]
        ok, n = _prove(table, lo, hi, joints[i], local[i], joints[k], local[k], limit[p],
                       max_boxes)
        proven[p] = ok
        boxes[p] = n
