"""Compiled per-cycle kernels of the safety layer (numba), on packed model arrays.

The guard evaluates one or two configurations per control cycle. Done with numpy, the
arithmetic (5 joint placements, 25 points, 147 sphere-pair distances) costs far less
than the per-call overhead of the 20-odd numpy calls on tiny arrays; each kernel here does
one such step in one compiled call. A kernel's call overhead grows with its number of
arguments (about 75 ns each), so the model is packed into a few arrays once:

- ``chain`` (nj, 18): per joint, its placement in the parent's frame (rotation row-major
  in columns 0-8, translation 9-11), its unit axis in its own frame (12-14), the parent
  joint (15), its index into q (16) and 1.0 if prismatic (17); joint 0 is the world;
- ``points`` (K, 4): per point, its position in its joint's frame (0-2) and the joint (3);
- ``pairs`` (P, 3): per checked sphere pair, the two point indices and r_i + r_j + buffer.

Placements follow Pinocchio's convention: oMi[j] = oMi[parent] * jointPlacement[j] *
motion(q_j) (the tests check them against Pinocchio). Nothing here knows a particular
robot.
"""

from __future__ import annotations

import math

import numpy as np
from numba import njit

from modelctl.kinematics.chain import Chain


def pack_chain(chain: Chain) -> np.ndarray:
    """The (nj, 18) joint table of :mod:`.kernels` from a :class:`Chain`."""
    nj = chain.njoints
    out = np.zeros((nj, 18))
    for j in range(nj):
        out[j, 0:9] = chain.rotations[j].reshape(9)
        out[j, 9:12] = chain.translations[j]
        out[j, 12:15] = chain.axes[j]
        out[j, 15] = chain.parents[j] if j > 0 else -1
        out[j, 16] = chain.q_index[j]
        out[j, 17] = 1.0 if chain.prismatic[j] else 0.0
    return out


def pack_points(joints: np.ndarray, local: np.ndarray) -> np.ndarray:
    """The (K, 4) point table: local position and parent joint."""
    out = np.zeros((len(joints), 4))
    out[:, :3] = np.asarray(local, dtype=float).reshape(-1, 3)
    out[:, 3] = joints
    return out


def pack_pairs(pair_i: np.ndarray, pair_j: np.ndarray, limit: np.ndarray) -> np.ndarray:
    """The (P, 3) pair table: the two sphere indices and the contact distance."""
    return np.column_stack([pair_i, pair_j, limit]).astype(float).reshape(-1, 3)


@njit(cache=True, nogil=True)
def _place(H, chain, j, c, s, qj):  # pragma: no cover - compiled
    """Joint j's world placement from its parent's: c, s = cos q_j, sin q_j."""
    par = int(chain[j, 15])
    # R = Rp @ Rj (placement), p = pp + Rp @ tj
    for r in range(3):
        a0, a1, a2 = H[par, 3 * r], H[par, 3 * r + 1], H[par, 3 * r + 2]
        for col in range(3):
            H[j, 3 * r + col] = a0 * chain[j, col] + a1 * chain[j, 3 + col] \
                + a2 * chain[j, 6 + col]
        H[j, 9 + r] = H[par, 9 + r] + a0 * chain[j, 9] + a1 * chain[j, 10] + a2 * chain[j, 11]
    x, y, z = chain[j, 12], chain[j, 13], chain[j, 14]
    if chain[j, 17] > 0.5:                          # prismatic: slide along R a
        for r in range(3):
            H[j, 9 + r] += qj * (H[j, 3 * r] * x + H[j, 3 * r + 1] * y + H[j, 3 * r + 2] * z)
        return
    # revolute: R <- R Rot(a, q), Rot = c I + s [a]x + (1 - c) a a^T (Rodrigues)
    v = 1.0 - c
    m00, m01, m02 = c + v * x * x, v * x * y - s * z, v * x * z + s * y
    m10, m11, m12 = v * x * y + s * z, c + v * y * y, v * y * z - s * x
    m20, m21, m22 = v * x * z - s * y, v * y * z + s * x, c + v * z * z
    for r in range(3):
        a0, a1, a2 = H[j, 3 * r], H[j, 3 * r + 1], H[j, 3 * r + 2]
        H[j, 3 * r] = a0 * m00 + a1 * m10 + a2 * m20
        H[j, 3 * r + 1] = a0 * m01 + a1 * m11 + a2 * m21
        H[j, 3 * r + 2] = a0 * m02 + a1 * m12 + a2 * m22


@njit(cache=True, nogil=True)
def _origin(H):  # pragma: no cover - compiled
    for a in range(12):
        H[0, a] = 0.0
    H[0, 0] = H[0, 4] = H[0, 8] = 1.0


@njit(cache=True, nogil=True)
def forward(q, chain, H):  # pragma: no cover - compiled
    """World placements H (nj, 12) of every joint: rotation row-major (0-8), origin (9-11)."""
    _origin(H)
    for j in range(1, chain.shape[0]):
        qj = q[int(chain[j, 16])]
        _place(H, chain, j, math.cos(qj), math.sin(qj), qj)


@njit(cache=True, nogil=True)
def evaluate(q, chain, points, pairs, H, world, diffs, margins):  # pragma: no cover
    """Placements, world points (K, 3), pair differences (P, 3) and margins (P,).

    Returns the index of the smallest pair margin (-1 without pairs).
    """
    forward(q, chain, H)
    for k in range(points.shape[0]):
        j = int(points[k, 3])
        lx, ly, lz = points[k, 0], points[k, 1], points[k, 2]
        for r in range(3):
            world[k, r] = H[j, 3 * r] * lx + H[j, 3 * r + 1] * ly + H[j, 3 * r + 2] * lz \
                + H[j, 9 + r]
    worst, best = -1, np.inf
    for p in range(pairs.shape[0]):
        i, k = int(pairs[p, 0]), int(pairs[p, 1])
        dx = world[i, 0] - world[k, 0]
        dy = world[i, 1] - world[k, 1]
        dz = world[i, 2] - world[k, 2]
        diffs[p, 0], diffs[p, 1], diffs[p, 2] = dx, dy, dz
        m = math.sqrt(dx * dx + dy * dy + dz * dz) - pairs[p, 2]
        margins[p] = m
        if m < best or worst < 0:
            best, worst = m, p
    return worst


@njit(cache=True, nogil=True)
def point_jacobians(chain, points, H, world, J):  # pragma: no cover - compiled
    """Position Jacobians J (K, 3, nv) of every world point (world axes).

    Column of an ancestor joint k of the point's joint: a_k x (x - o_k) for a revolute
    joint, a_k for a prismatic one (a_k = R_k axis_k in world axes); zero elsewhere.
    """
    J[:] = 0.0
    for p in range(points.shape[0]):
        j = int(points[p, 3])
        while j > 0:
            v = int(chain[j, 16])
            x, y, z = chain[j, 12], chain[j, 13], chain[j, 14]
            ax = H[j, 0] * x + H[j, 1] * y + H[j, 2] * z
            ay = H[j, 3] * x + H[j, 4] * y + H[j, 5] * z
            az = H[j, 6] * x + H[j, 7] * y + H[j, 8] * z
            if chain[j, 17] > 0.5:
                J[p, 0, v], J[p, 1, v], J[p, 2, v] = ax, ay, az
            else:
                rx = world[p, 0] - H[j, 9]
                ry = world[p, 1] - H[j, 10]
                rz = world[p, 2] - H[j, 11]
                J[p, 0, v] = ay * rz - az * ry
                J[p, 1, v] = az * rx - ax * rz
                J[p, 2, v] = ax * ry - ay * rx
            j = int(chain[j, 15])


@njit(cache=True, nogil=True)
def pair_rows(margins, diffs, pairs, J, active, G, h, tighten):  # pragma: no cover
    """Rows of the ``len(active)`` closest pairs: d + n^T (J_i - J_j) dq >= limit + tighten.

    Written as G dq <= h with G = -n^T (J_i - J_j), h = margin - tighten, n the unit
    direction from centre j to centre i; ``active`` receives the pairs, closest first.
    """
    rows = active.shape[0]
    n_pairs = margins.shape[0]
    count = 0
    for p in range(n_pairs):                       # insertion into a sorted short list
        m = margins[p]
        if count == rows and m >= margins[active[rows - 1]]:
            continue
        k = count if count < rows else rows - 1
        while k > 0 and margins[active[k - 1]] > m:
            active[k] = active[k - 1]
            k -= 1
        active[k] = p
        if count < rows:
            count += 1
    nv = G.shape[1]
    for r in range(rows):
        p = active[r]
        i, k = int(pairs[p, 0]), int(pairs[p, 1])
        dist = margins[p] + pairs[p, 2]
        h[r] = margins[p] - tighten
        if dist < 1e-12:                           # coincident centres: no direction
            G[r, :] = 0.0
            continue
        nx, ny, nz = diffs[p, 0] / dist, diffs[p, 1] / dist, diffs[p, 2] / dist
        for v in range(nv):
            G[r, v] = -(nx * (J[i, 0, v] - J[k, 0, v]) + ny * (J[i, 1, v] - J[k, 1, v])
                        + nz * (J[i, 2, v] - J[k, 2, v]))


@njit(cache=True, nogil=True)
def height_margins(world, first, lift, out):  # pragma: no cover - compiled
    """z - lift of the world points from ``first`` on; returns the smallest (inf if none)."""
    best = np.inf
    for k in range(out.shape[0]):
        m = world[first + k, 2] - lift[k]
        out[k] = m
        if m < best:
            best = m
    return best


@njit(cache=True, nogil=True)
def box_margin(q, lower, upper):  # pragma: no cover - compiled
    """min over joints of min(q - lower, upper - q) (negative outside the box)."""
    best = np.inf
    for k in range(q.shape[0]):
        m = min(q[k] - lower[k], upper[k] - q[k])
        if m < best:
            best = m
    return best


@njit(cache=True, nogil=True)
def step_margin(q, q_prev, step):  # pragma: no cover - compiled
    """min over joints of step - |q - q_prev|."""
    best = np.inf
    for k in range(q.shape[0]):
        m = step[k] - abs(q[k] - q_prev[k])
        if m < best:
            best = m
    return best


@njit(cache=True, nogil=True)
def all_finite(x):  # pragma: no cover - compiled
    for k in range(x.shape[0]):  # noqa: SIM110 - numba compiles loops, not all(generator)
        if not math.isfinite(x[k]):
            return False
    return True


def batch_min(Q: np.ndarray, chain: np.ndarray, points: np.ndarray, pairs: np.ndarray,
              best: np.ndarray, which: np.ndarray, chunk: int = 4096) -> None:
    """Smallest pair margin ``best`` (N,) and its pair ``which`` (N,) of configurations Q.

    The sines and cosines of a chunk of configurations are numpy's (vectorised); the rest
    is one compiled pass per configuration (:func:`_batch_chunk`).
    """
    joints = points[:, 3].astype(np.int64)
    local = np.ascontiguousarray(points[:, :3])
    # pairs that are often the closest go first, so the squared-distance test skips more
    # square roots: order them by how often each was the closest in the first chunk
    order = np.arange(len(pairs))
    for start in range(0, Q.shape[0], chunk):
        q = Q[start: start + chunk]
        table = pairs[order]
        w = which[start: start + chunk]
        _batch_chunk(q, np.cos(q), np.sin(q), chain, joints, local,
                     table[:, 0].astype(np.int64), table[:, 1].astype(np.int64),
                     np.ascontiguousarray(table[:, 2]), best[start: start + chunk], w)
        w[:] = order[w]
        if start == 0 and len(pairs):
            order = np.argsort(-np.bincount(w, minlength=len(pairs)), kind="stable")


@njit(cache=True, nogil=True)
def _batch_chunk(Q, C, S, chain, joints, local, pi, pk, limit, best, which
                 ):  # pragma: no cover - compiled
    nj, k_points, n_pairs = chain.shape[0], joints.shape[0], pi.shape[0]
    H = np.empty((nj, 12))
    world = np.empty((k_points, 3))
    _origin(H)
    for n in range(Q.shape[0]):
        for j in range(1, nj):
            v = int(chain[j, 16])
            _place(H, chain, j, C[n, v], S[n, v], Q[n, v])
        for k in range(k_points):
            j = joints[k]
            lx, ly, lz = local[k, 0], local[k, 1], local[k, 2]
            world[k, 0] = H[j, 0] * lx + H[j, 1] * ly + H[j, 2] * lz + H[j, 9]
            world[k, 1] = H[j, 3] * lx + H[j, 4] * ly + H[j, 5] * lz + H[j, 10]
            world[k, 2] = H[j, 6] * lx + H[j, 7] * ly + H[j, 8] * lz + H[j, 11]
        # compare squared distances against (limit + best)^2; one square root per improvement
        b, w = np.inf, -1
        for p in range(n_pairs):
            i, k = pi[p], pk[p]
            dx = world[i, 0] - world[k, 0]
            dy = world[i, 1] - world[k, 1]
            dz = world[i, 2] - world[k, 2]
            d2 = dx * dx + dy * dy + dz * dz
            reach = limit[p] + b
            if w >= 0 and (reach < 0.0 or d2 >= reach * reach):
                continue                   # this pair's margin cannot be below b
            m = math.sqrt(d2) - limit[p]
            if m < b or w < 0:
                b, w = m, p
        best[n] = b
        which[n] = w


@njit(cache=True, nogil=True)
def violation(x, G, h, lb, ub):  # pragma: no cover - compiled
    """Largest violation of lb <= x <= ub and G x <= h (0 when x satisfies all)."""
    worst = 0.0
    for k in range(x.shape[0]):
        worst = max(worst, lb[k] - x[k], x[k] - ub[k])
    for r in range(G.shape[0]):
        s = 0.0
        for k in range(x.shape[0]):
            s += G[r, k] * x[k]
        worst = max(worst, s - h[r])
    return worst


@njit(cache=True, nogil=True)
def soften_rows(h, tighten, base_safe):  # pragma: no cover - compiled
    """Tighten rows G dq <= h by ``tighten``, never below dq = 0 when the base is safe.

    A row's h is its rule's margin at the base configuration (to first order, the margin
    after the step is h - G dq). Tightening asks the step to keep ``tighten`` in reserve
    against linearisation error; from a safe base (every margin >= 0) it asks for at most
    the margin there is (h = max(h - tighten, 0)), so dq = 0 stays feasible.
    """
    for r in range(h.shape[0]):
        t = h[r] - tighten
        h[r] = max(t, 0.0) if base_safe else t


@njit(cache=True, nogil=True)
def shrink_box(lb, ub, shrink):  # pragma: no cover - compiled
    """Shrink lb <= dq <= ub by ``shrink`` on each side, but never past dq = 0.

    Returns the first index whose box is empty (lb > ub), or -1.
    """
    empty = -1
    for k in range(lb.shape[0]):
        if lb[k] <= 0.0:
            lb[k] = min(lb[k] + shrink, 0.0)
        if ub[k] >= 0.0:
            ub[k] = max(ub[k] - shrink, 0.0)
        if empty < 0 and lb[k] > ub[k]:
            empty = k
    return empty


@njit(cache=True, nogil=True)
def clip_into(q_cmd, base, lb, ub, out):  # pragma: no cover - compiled
    """out = base + clip(q_cmd - base, lb, ub); returns whether anything was clipped."""
    clipped = False
    for k in range(q_cmd.shape[0]):
        d = q_cmd[k] - base[k]
        if d < lb[k]:
            d, clipped = lb[k], True
        elif d > ub[k]:
            d, clipped = ub[k], True
        out[k] = base[k] + d
    return clipped
