"""Compiled per-cycle kernels of the safety layer (numba), on packed model arrays.

The guard evaluates one or two configurations per control cycle. Done with numpy, the
arithmetic (5 joint placements, 25 points, 147 sphere-pair distances) costs far less
than the per-call overhead of the 20-odd numpy calls on tiny arrays; each kernel here does
one such step in one compiled call. A kernel's call overhead grows with its number of
arguments (about 75 ns each), so the model is packed into a few arrays once:

- ``chain`` (nj, 20): per joint, its placement in the parent's frame (rotation row-major
  in columns 0-8, translation 9-11), its unit axis in its own frame (12-14), the parent
  joint (15), its index into q (16), 1.0 if prismatic (17), and the scale (18) and offset
  (19) of its value: joint j moves by scale q[index] + offset ((1, 0) but for a mimic
  joint, which follows its leader); joint 0 is the world;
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
    """The (nj, 20) joint table of :mod:`.kernels` from a :class:`Chain`."""
    nj = chain.njoints
    out = np.zeros((nj, 20))
    out[:, 18] = chain.scale or 1.0
    out[:, 19] = chain.offset or 0.0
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
        qj = chain[j, 18] * q[int(chain[j, 16])] + chain[j, 19]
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
def same(a, b):  # pragma: no cover - compiled
    """a == b element by element (1-D, same length)."""
    equal = True
    for k in range(a.shape[0]):
        if a[k] != b[k]:
            equal = False
            break
    return equal


@njit(cache=True, nogil=True)
def weighted_pull(target, q, w, c):  # pragma: no cover - compiled
    """c = -w * (target - q): the linear term of min 1/2 |q + dq - target|^2_W."""
    for k in range(q.shape[0]):
        c[k] = -w[k] * (target[k] - q[k])


@njit(cache=True, nogil=True)
def all_finite(x):  # pragma: no cover - compiled
    """No NaN and no infinity in x (1-D)."""
    ok = True
    for k in range(x.shape[0]):
        if not math.isfinite(x[k]):
            ok = False
            break
    return ok


def batch_min(Q: np.ndarray, chain: np.ndarray, points: np.ndarray, pairs: np.ndarray,
              best: np.ndarray, which: np.ndarray, block: int = 64) -> None:
    """Smallest pair margin ``best`` (N,) and its pair ``which`` (N,) of configurations Q.

    The sines and cosines are numpy's (vectorised); the rest is compiled and works on
    blocks of ``block`` configurations in component-major layout (:func:`_batch_blocks`),
    so that every inner loop runs over contiguous configurations and vectorises.
    """
    joints = points[:, 3].astype(np.int64)
    local = np.ascontiguousarray(points[:, :3])
    pi, pk = pairs[:, 0].astype(np.int64), pairs[:, 1].astype(np.int64)
    limit = np.ascontiguousarray(pairs[:, 2])
    # per joint j >= 1 (column j - 1), its value: q itself unless mimic joints follow
    # others (or joints are not in the order of q)
    index = chain[1:, 16].astype(np.int64)
    scale, offset = chain[1:, 18], chain[1:, 19]
    if (np.array_equal(index, np.arange(Q.shape[1])) and (scale == 1.0).all()
            and (offset == 0.0).all()):
        values = Q
    else:
        values = Q[:, index] * scale + offset
    _batch_blocks(values, np.cos(values), np.sin(values), chain, joints, local, pi, pk, limit,
                  best, which, block)


@njit(cache=True, nogil=True)
def _batch_blocks(Q, C, S, chain, joints, local, pi, pk, limit, best, which, block
                  ):  # pragma: no cover - compiled
    nj, k_points = chain.shape[0], joints.shape[0]
    H = np.zeros((nj, 12, block))                 # placements: H[j, a, n]
    world = np.empty((k_points, 3, block))         # points: world[k, r, n]
    T = np.empty((12, block))
    for n in range(block):
        H[0, 0, n] = H[0, 4, n] = H[0, 8, n] = 1.0
    for start in range(0, Q.shape[0], block):
        stop = min(Q.shape[0], start + block)
        _batch_block(Q[start:stop], C[start:stop], S[start:stop], chain, joints, local,
                     pi, pk, limit, best[start:stop], which[start:stop], H, world, T)


@njit(cache=True, nogil=True)
def _batch_block(Q, C, S, chain, joints, local, pi, pk, limit, best, which, H, world, T
                 ):  # pragma: no cover - compiled
    """One block: the same steps as :func:`forward` and :func:`evaluate`, per configuration."""
    size = Q.shape[0]
    for j in range(1, chain.shape[0]):
        par = int(chain[j, 15])
        for r in range(3):
            for col in range(3):
                c0, c1, c2 = chain[j, col], chain[j, 3 + col], chain[j, 6 + col]
                for n in range(size):
                    T[3 * r + col, n] = H[par, 3 * r, n] * c0 + H[par, 3 * r + 1, n] * c1 \
                        + H[par, 3 * r + 2, n] * c2
            t0, t1, t2 = chain[j, 9], chain[j, 10], chain[j, 11]
            for n in range(size):
                H[j, 9 + r, n] = H[par, 9 + r, n] + H[par, 3 * r, n] * t0 \
                    + H[par, 3 * r + 1, n] * t1 + H[par, 3 * r + 2, n] * t2
        x, y, z = chain[j, 12], chain[j, 13], chain[j, 14]
        if chain[j, 17] > 0.5:                      # prismatic
            for r in range(3):
                for n in range(size):
                    a0, a1, a2 = T[3 * r, n], T[3 * r + 1, n], T[3 * r + 2, n]
                    H[j, 3 * r, n], H[j, 3 * r + 1, n], H[j, 3 * r + 2, n] = a0, a1, a2
                    H[j, 9 + r, n] += Q[n, j - 1] * (a0 * x + a1 * y + a2 * z)
            continue
        for n in range(size):                       # revolute (Rodrigues, as _place)
            c, s = C[n, j - 1], S[n, j - 1]
            w = 1.0 - c
            m00, m01, m02 = c + w * x * x, w * x * y - s * z, w * x * z + s * y
            m10, m11, m12 = w * x * y + s * z, c + w * y * y, w * y * z - s * x
            m20, m21, m22 = w * x * z - s * y, w * y * z + s * x, c + w * z * z
            for r in range(3):
                a0, a1, a2 = T[3 * r, n], T[3 * r + 1, n], T[3 * r + 2, n]
                H[j, 3 * r, n] = a0 * m00 + a1 * m10 + a2 * m20
                H[j, 3 * r + 1, n] = a0 * m01 + a1 * m11 + a2 * m21
                H[j, 3 * r + 2, n] = a0 * m02 + a1 * m12 + a2 * m22
    for k in range(joints.shape[0]):
        j = joints[k]
        lx, ly, lz = local[k, 0], local[k, 1], local[k, 2]
        for r in range(3):
            for n in range(size):
                world[k, r, n] = H[j, 3 * r, n] * lx + H[j, 3 * r + 1, n] * ly \
                    + H[j, 3 * r + 2, n] * lz + H[j, 9 + r, n]
    for n in range(size):
        best[n] = np.inf
        which[n] = -1
    for p in range(pi.shape[0]):
        i, k, lim = pi[p], pk[p], limit[p]
        for n in range(size):
            dx = world[i, 0, n] - world[k, 0, n]
            dy = world[i, 1, n] - world[k, 1, n]
            dz = world[i, 2, n] - world[k, 2, n]
            m = math.sqrt(dx * dx + dy * dy + dz * dz) - lim
            better = m < best[n]
            which[n] = p if better else which[n]
            best[n] = m if better else best[n]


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


@njit(cache=True, nogil=True)
def limit_bounds(q, lower, upper, tighten, lb, ub):  # pragma: no cover - compiled
    """Intersect lb <= dq <= ub with lower + tighten <= q + dq <= upper - tighten."""
    for k in range(q.shape[0]):
        lb[k] = max(lb[k], lower[k] + tighten - q[k])
        ub[k] = min(ub[k], upper[k] - tighten - q[k])


@njit(cache=True, nogil=True)
def step_bounds(step, lb, ub):  # pragma: no cover - compiled
    """Intersect lb <= dq <= ub with |dq| <= step."""
    for k in range(step.shape[0]):
        lb[k] = max(lb[k], -step[k])
        ub[k] = min(ub[k], step[k])


@njit(cache=True, nogil=True)
def height_rows(J, world, first, lift, tighten, G, h):  # pragma: no cover - compiled
    """Rows of z - lift >= tighten for the points from ``first`` on: G = -dz/dq, h."""
    for r in range(G.shape[0]):
        h[r] = world[first + r, 2] - lift[r] - tighten
        for v in range(G.shape[1]):
            G[r, v] = -J[first + r, 2, v]


@njit(cache=True, nogil=True)
def _gram_solve(NT, q, rhs, L, out):  # pragma: no cover - compiled
    """Solve (N N^T) out = rhs by Cholesky, N = the first q rows of NT (q x n).

    Returns False when the Gram matrix is (numerically) singular.
    """
    n = NT.shape[1]
    for i in range(q):
        for j in range(i + 1):
            s = 0.0
            for k in range(n):
                s += NT[i, k] * NT[j, k]
            for k in range(j):
                s -= L[i, k] * L[j, k]
            if i == j:
                if s <= 1e-14:
                    return False
                L[i, i] = math.sqrt(s)
            else:
                L[i, j] = s / L[j, j]
    for i in range(q):                             # L z = rhs
        s = rhs[i]
        for k in range(i):
            s -= L[i, k] * out[k]
        out[i] = s / L[i, i]
    for i in range(q - 1, -1, -1):                 # L^T out = z
        s = out[i]
        for k in range(i + 1, q):
            s -= L[k, i] * out[k]
        out[i] = s / L[i, i]
    return True


@njit(cache=True, nogil=True)
def active_set_qp(w, c, G, h, lb, ub, A, work, x):  # pragma: no cover - compiled
    """min 1/2 x^T diag(w) x + c^T x  s.t.  G x <= h, lb <= x <= ub, from x = 0.

    A primal active-set method (Nocedal & Wright, Numerical Optimization, 2nd ed.,
    algorithm 16.3) in the scaled variable y = sqrt(w) x, where the objective is
    1/2 |y - y_d|^2. It needs a feasible start, which from a safe q_prev dq = 0 is;
    every iterate stays feasible. Each iteration projects the step onto the null space
    of the active rows (a Cholesky solve with their Gram matrix, at most n x n), then
    either moves to the first blocking row (which joins the active set) or, at the
    equality-constrained minimum, drops an active row with a negative multiplier (the
    lowest-numbered: Bland's rule against cycling among rows active at the start).

    Scratch: ``A`` (2n + m + 2n, n) and ``work`` (at least 8n + m). Returns the number of
    iterations (> 0) on success (x holds the minimiser), -1 if x = 0 is infeasible, -2
    at the iteration limit, -3 if the active rows become numerically dependent.
    """
    n, m = w.shape[0], G.shape[0]
    rows = 2 * n + m
    NT = A[rows: rows + n]                         # active rows (normalised, scaled)
    L = A[rows + n: rows + 2 * n]                  # Cholesky factor of their Gram matrix
    # rows scaled to y and normalised; constant rows (all zero) are checked and dropped
    count = 0
    b = work[8 * n: 8 * n + rows]
    for r in range(rows):
        if r < n:
            bound = ub[r]
            for k in range(n):
                A[count, k] = 0.0
            A[count, r] = 1.0
        elif r < 2 * n:
            bound = -lb[r - n]
            for k in range(n):
                A[count, k] = 0.0
            A[count, r - n] = -1.0
        else:
            bound = h[r - 2 * n]
            for k in range(n):
                A[count, k] = G[r - 2 * n, k]
        if bound < 0.0:
            return -1                              # x = 0 violates this row
        if bound >= 1e30:
            continue
        norm = 0.0
        for k in range(n):
            A[count, k] /= math.sqrt(w[k])
            norm += A[count, k] * A[count, k]
        norm = math.sqrt(norm)
        if norm < 1e-12:
            continue
        for k in range(n):
            A[count, k] /= norm
        b[count] = bound / norm
        count += 1
    y = work[0:n]
    yd = work[n:2 * n]
    p = work[2 * n:3 * n]
    g = work[3 * n:4 * n]
    lam = work[4 * n:5 * n]
    rhs = work[5 * n:6 * n]
    active = work[6 * n:7 * n]                     # row numbers of the active set
    q = 0
    for k in range(n):
        y[k] = 0.0
        yd[k] = -c[k] / math.sqrt(w[k])
    limit = 4 * (count + n) + 20
    for it in range(1, limit + 1):
        scale = 0.0
        for k in range(n):
            g[k] = yd[k] - y[k]
            scale = max(scale, abs(g[k]))
        tol = 1e-12 * (1.0 + scale)
        # multipliers lam = (N N^T)^-1 N g and step p = g - N^T lam
        for i in range(q):
            s = 0.0
            for k in range(n):
                s += NT[i, k] * g[k]
            rhs[i] = s
        if q > 0 and not _gram_solve(NT, q, rhs, L, lam):
            return -3
        step = 0.0
        for k in range(n):
            s = g[k]
            for i in range(q):
                s -= NT[i, k] * lam[i]
            p[k] = s
            step = max(step, abs(s))
        if step <= tol or q == n:
            drop = -1
            for i in range(q):
                if lam[i] < -tol and (drop < 0 or active[i] < active[drop]):
                    drop = i
            if drop < 0:
                for k in range(n):
                    x[k] = y[k] / math.sqrt(w[k])
                return it
            for i in range(drop, q - 1):
                active[i] = active[i + 1]
                for k in range(n):
                    NT[i, k] = NT[i + 1, k]
            q -= 1
            continue
        alpha, block = 1.0, -1
        for r in range(count):
            member = False
            for i in range(q):
                if int(active[i]) == r:
                    member = True
            if member:
                continue
            ap = 0.0
            ay = 0.0
            for k in range(n):
                ap += A[r, k] * p[k]
                ay += A[r, k] * y[k]
            if ap > 1e-9 * step:
                s = max((b[r] - ay) / ap, 0.0)
                if s < alpha:
                    alpha, block = s, r
        for k in range(n):
            y[k] += alpha * p[k]
        if block >= 0:
            active[q] = block
            for k in range(n):
                NT[q, k] = A[block, k]
            q += 1
    return -2
