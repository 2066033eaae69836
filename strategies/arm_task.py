"""The five task components of the Schunk arm a Cartesian command can follow, and their solvers.

The task is x = (p, θd, q5): p the cutter tip (m, base frame), θd = q2 + q3 + q4 the
approach angle (eq. 4.16, rad, positive = pointing down), q5 the wrist roll (rad). Five
components for five joints. Why these: joints 2-4 pitch about parallel axes, all
perpendicular to the vertical plane through the base axis that joint 1 turns, and the roll
axis lies in that plane (``docs/architecture.md``, the DH table): the tool axis (the
approach x4) always lies in the vertical plane through the base axis and the cutter tip.
Of a tool orientation the arm can follow the pitch in that plane (θd) and the roll about
the tool axis (q5); a yaw out of that plane it cannot.

**Weights.** Angles enter the task in metres, multiplied by ``length`` L: W = diag(1, 1,
1, L, L). With the shipped L = 0.01 m, 0.1 rad of approach or roll weighs as much as 1 mm
of the tip: where the task cannot be followed whole (at the edge of the workspace, at a joint limit,
near a singularity) the damped least squares below gives up the angles before the
position.

**The measure** of how near the task is to singular: σ5, the smallest singular value of
W J (J the 5×5 task Jacobian), m/rad: the slowest task speed per unit joint speed in the
worst direction. Its structure makes it cheap and exact: in the basis (t̂, r̂, ẑ) of the
arm's vertical plane (t̂ horizontal across it) W J is block diagonal, so its singular
values are

- |r|, the cutter tip's horizontal distance from the base axis (joint 1 moves the tip
  along t̂ at r per rad; 0 on the base axis: the azimuth is undefined);
- L, the roll (q5 moves nothing but itself: the tip lies on the roll axis);
- the three singular values of the in-plane block B (rows r, z, L·θd; columns q2, q3, q4),
  with det B = −L a2 a3 sin q3: singular with the elbow stretched (q3 = 0) or folded.

σ5 = min(|r|, L, σ_min(B)); σ_min(B) = |det B| / (σ1 σ2), with σ1² ≥ σ2² the two largest
eigenvalues of BᵀB (closed form of a symmetric 3×3), so it is accurate down to 0.
``tests/strategies/test_arm_task.py`` checks it against numpy's SVD of Pinocchio's W J.
Over the workspace σ5 ≈ 0.002 |sin q3| m/rad with L = 0.01 m (about 0.016 |sin q3| with
L = 0.1 m): singular with the elbow stretched.

**Solvers.** :meth:`ArmTask.closed_form`: the closed-form inverse kinematics of thesis §4
(:func:`modelctl.kinematics.schunk.ik_batch`) for the tcp that puts the cutter tip at p
with the approach θd, on a given elbow branch and reach (front/back), inside joint bounds;
None where there is no such solution. :meth:`ArmTask.dls_step`: one damped least-squares
step on Pinocchio's Jacobian of the task, dq = (AᵀA + λ²I)⁻¹ Aᵀ W e (A = W J), joints that
would leave their bounds held at the bound and the step solved again for the others.
"""

from __future__ import annotations

import math

import numpy as np
import pinocchio as pin

from modelctl.kinematics import schunk
from modelctl.model import LOCAL_WORLD_ALIGNED, RobotModel

#: number of task components (and of joints)
SIZE = 5
#: the position step is damped where the tip's own smallest singular value σp (m/rad) is
#: below this: λp² = λ² (1 − (σp/λ)²) with λ = this. In the workspace σp is 0.2-0.9 m/rad
#: (no damping); it falls to 0 only with the arm straight (q3 = q4 = 0, the start pose) or
#: the tip on the base axis. With λ = 0.1 the step's gain in the weakest direction stays
#: below 1/λ = 10 rad/m, that of an ordinary direction: a target the tip cannot reach does
#: not take the joint budget of the cycle from the directions it can
POSITION_DAMPING = 0.1
#: the null space of the position step (where the angle step may move) is that of J with
#: this tiny damping, m/rad: a projector to 1e-5 wherever σp > 0.3 mm/rad
NULL_DAMPING = 1e-3
#: spacing of the approaches :meth:`ArmTask.nearest_in_limits` tries, rad
APPROACH_GRID = 0.02
#: points per round of the refinement of the approach's boundary in nearest_in_limits
REFINE = 31
#: a floor on λ² of the angle step (its normal equations stay regular with joints held)
_LAMBDA2_FLOOR = 1e-12


def _wrap(a: float) -> float:
    """``a`` wrapped to [−π, π)."""
    return (a + math.pi) % (2.0 * math.pi) - math.pi


class ArmTask:
    """The task x = (p, θd, q5) of a Schunk-like arm: values, the measure σ5, the closed
    form and the damped least-squares step (module docstring). ``frame``: the cutter tip
    frame of the model; ``dh``: the closed form's parameters (``[analytic]``)."""

    def __init__(self, model: RobotModel, dh: schunk.SchunkDH, frame: str,
                 length: float = 0.01) -> None:
        if model.nv != SIZE:
            raise ValueError(f"the Cartesian task needs a {SIZE}-joint arm, got {model.nv}")
        if not length > 0:
            raise ValueError("the angle length must be positive (m)")
        self.model = model
        self.dh = dh
        self.length = float(length)
        self.frame = model.frame_id(frame)
        self.L4 = dh.a4 + dh.cutter
        self._ws = model.workspace()
        self._W = np.array([1.0, 1.0, 1.0, self.length, self.length])
        self._A = np.zeros((SIZE, SIZE))
        self._angle_rows = np.array([[0.0, 1.0, 1.0, 1.0, 0.0], [0.0, 0.0, 0.0, 0.0, 1.0]])
        self._free = np.ones(SIZE, dtype=bool)
        self._grid = np.arange(-round(math.pi / APPROACH_GRID), round(math.pi / APPROACH_GRID)
                               + 1) * APPROACH_GRID
        self._fractions = np.arange(1, REFINE + 1) / (REFINE + 1)
        #: the null space projector of the last :meth:`dls_step`'s position step (5×5)
        self.null = np.zeros((SIZE, SIZE))

    # -- the task --------------------------------------------------------------------------
    def value(self, q: np.ndarray) -> tuple[float, float, float, float, float]:
        """x(q) = (p, θd, q5) by the closed form (the cutter tip of eq. 4.6)."""
        d = self.dh
        q1, q2, q3, q4, q5 = (float(v) for v in q)
        q23, q234 = q2 + q3, q2 + q3 + q4
        r = d.a2 * math.cos(q2) + d.a3 * math.cos(q23) + self.L4 * math.cos(q234)
        z = d.d1 - (d.a2 * math.sin(q2) + d.a3 * math.sin(q23) + self.L4 * math.sin(q234))
        return (math.cos(q1) * r, math.sin(q1) * r, z, q234, q5)

    def reach(self, q: np.ndarray) -> float:
        """r: the cutter tip's horizontal distance from the base axis along the arm's
        azimuth (negative when reaching back over the base)."""
        d = self.dh
        q2, q23 = float(q[1]), float(q[1] + q[2])
        return (d.a2 * math.cos(q2) + d.a3 * math.cos(q23)
                + self.L4 * math.cos(q23 + float(q[3])))

    def measure(self, q: np.ndarray) -> float:
        """σ5: the smallest singular value of W J at ``q`` (m/rad; module docstring)."""
        d, L, L4 = self.dh, self.length, self.L4
        q2, q3 = float(q[1]), float(q[2])
        q23 = q2 + q3
        q234 = q23 + float(q[3])
        s2, s23, s234 = math.sin(q2), math.sin(q23), math.sin(q234)
        c2, c23, c234 = math.cos(q2), math.cos(q23), math.cos(q234)
        # B: rows (dr, dz, L dθd), columns q2, q3, q4 (dr/dqk = -Sk, dz/dqk = -Ck)
        S4, C4 = L4 * s234, L4 * c234
        S3, C3 = d.a3 * s23 + S4, d.a3 * c23 + C4
        S2, C2 = d.a2 * s2 + S3, d.a2 * c2 + C3
        r = C2        # the tip's reach along the azimuth (= dz/dq2 up to the sign)
        # BᵀB (symmetric 3×3)
        LL = L * L
        a00 = S2 * S2 + C2 * C2 + LL
        a11 = S3 * S3 + C3 * C3 + LL
        a22 = S4 * S4 + C4 * C4 + LL
        a01 = S2 * S3 + C2 * C3 + LL
        a02 = S2 * S4 + C2 * C4 + LL
        a12 = S3 * S4 + C3 * C4 + LL
        lam1, lam2 = _largest_two(a00, a11, a22, a01, a02, a12)
        det = L * d.a2 * d.a3 * abs(math.sin(q3))
        small = det / math.sqrt(lam1 * lam2) if lam1 * lam2 > 0.0 else 0.0
        return min(abs(r), L, small)

    def position_measure(self, q: np.ndarray) -> float:
        """σp: the smallest singular value of the cutter tip's position Jacobian (m/rad):
        min(|r|, σ_min of the in-plane 2×3 block (dr, dz) over q2, q3, q4)."""
        d, L4 = self.dh, self.L4
        q2 = float(q[1])
        q23 = q2 + float(q[2])
        q234 = q23 + float(q[3])
        S4, C4 = L4 * math.sin(q234), L4 * math.cos(q234)
        S3, C3 = d.a3 * math.sin(q23) + S4, d.a3 * math.cos(q23) + C4
        S2, C2 = d.a2 * math.sin(q2) + S3, d.a2 * math.cos(q2) + C3
        g00 = S2 * S2 + S3 * S3 + S4 * S4
        g11 = C2 * C2 + C3 * C3 + C4 * C4
        g01 = S2 * C2 + S3 * C3 + S4 * C4
        half, det = 0.5 * (g00 + g11), g00 * g11 - g01 * g01
        low = det / (half + math.sqrt(max(half * half - det, 0.0))) if half > 0 else 0.0
        return min(abs(C2), math.sqrt(max(low, 0.0)))

    def jacobian(self, q: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """(W J (5×5), p) at ``q`` from Pinocchio: the cutter tip's linear rows in world
        axes, then L·(0, 1, 1, 1, 0) and L·(0, 0, 0, 0, 1); p its position. The matrix is
        reused by the next call."""
        m, ws = self.model, self._ws
        J6 = pin.computeFrameJacobian(m.pin, ws.data, m.to_pinocchio(q, ws.q_pin),
                                      self.frame, LOCAL_WORLD_ALIGNED)
        A = self._A
        A[:3] = J6[:3]
        A[3] = (0.0, self.length, self.length, self.length, 0.0)
        A[4] = (0.0, 0.0, 0.0, 0.0, self.length)
        return A, ws.data.oMf[self.frame].translation

    # -- solvers ---------------------------------------------------------------------------
    def within_reach(self, x: tuple[float, ...], reach: str, bend: float = 0.0
                     ) -> tuple[float, ...]:
        """The nearest task the arm reaches (joint limits aside), the tip first: a tip
        beyond the arm's reach (a2 + a3 + L4 from the shoulder, L4 = a4 + cutter) is pulled
        onto it toward the shoulder; then θd is moved as little as it takes to put the
        wrist (joint 4, L4 behind the tip along the approach) within W of the shoulder, W
        the shoulder-wrist distance with the elbow bent by ``bend`` (a2 + a3 at 0: the
        elbow stretched, q3 = 0, on the singular set; a bend keeps a θd that had to give way
        off it). Where the tip is further than W + L4 from the shoulder, θd points the tool
        along the line from the shoulder. Unchanged when reachable with that bend.

        In the arm's vertical plane (r along the azimuth, z up), with c the tip seen from
        the shoulder (|c| = D, α = atan2(−c_z, c_r)) and u = (cos θd, −sin θd) the approach:
        |c − L4 u|² <= (a2 + a3)² ⟺ cos(θd − α) >= (D² + L4² − (a2 + a3)²) / (2 L4 D),
        an arc of θd around α (u along c), whose nearer end is taken. (The inner edge, |a2 − a3| =
        2 cm from the shoulder, is left to the joint limits.)"""
        px, py, pz, thd, q5 = x
        d, L4 = self.dh, self.L4
        rho = math.hypot(px, py)
        r = rho if reach == "front" else -rho
        cr, cz = r, pz - d.d1
        dist = math.hypot(cr, cz)
        if dist == 0.0:
            return x
        full = (d.a2 + d.a3 + L4) * (1.0 - 1e-12)
        arm = math.sqrt(d.a2 * d.a2 + d.a3 * d.a3 + 2.0 * d.a2 * d.a3 * math.cos(bend))
        arm *= 1.0 - 1e-12
        if dist > full:
            cr, cz = cr * full / dist, cz * full / dist
            dist = full
        cos_min = (dist * dist + L4 * L4 - arm * arm) / (2.0 * L4 * dist)
        alpha = math.atan2(-cz, cr)            # the θd that points u along c
        if cos_min > -1.0:                     # (>= 1: edge 0, θd = α)
            edge = math.acos(min(cos_min, 1.0))
            off = _wrap(thd - alpha)
            if abs(off) > edge:
                thd += math.copysign(edge, off) - off
        r2, z2 = cr, cz + d.d1
        if rho > 0.0 and r2 != r:
            f = r2 / r
            return (px * f, py * f, z2, thd, q5)
        return (px, py, z2, thd, q5)

    def nearest_in_limits(self, x: tuple[float, ...], elbow: str, reach: str,
                          q1_near: float, lower: np.ndarray, upper: np.ndarray
                          ) -> np.ndarray | None:
        """The closed-form solution for ``x``'s tip with the approach nearest to ``x``'s
        θd for which it lies inside [lower, upper] (the tip first, as in
        :meth:`within_reach`): all approaches within ±π of θd on a grid of
        :data:`APPROACH_GRID` rad in one vectorised call of the closed form, then the
        boundary on three finer grids of :data:`REFINE` points (to 0.02 / 32³ = 6e-7 rad).
        None when no approach fits."""
        px, py, pz, thd, q5 = x
        grid = self._grid + thd
        ok = self._solutions_ok(px, py, pz, grid, elbow, reach, lower, upper)
        if not ok.any():
            return None
        k = int(np.argmin(np.where(ok, np.abs(self._grid), np.inf)))
        good = float(grid[k])
        # the grid point next to it toward θd is outside: between the two, the feasible
        # approach nearest θd, on finer grids of REFINE points (3 rounds: 0.02 / 32³ rad)
        step = -math.copysign(APPROACH_GRID, float(self._grid[k]))
        bad = good + step if self._grid[k] != 0.0 else good
        for _ in range(3 if bad != good else 0):
            pts = good + (bad - good) * self._fractions
            ok = self._solutions_ok(px, py, pz, pts, elbow, reach, lower, upper)
            if ok.any():
                j = int(np.flatnonzero(ok)[-1])
                good = float(pts[j])
                if j + 1 < len(pts):
                    bad = float(pts[j + 1])
            else:
                bad = float(pts[0])
        return self.closed_form((px, py, pz, good, q5), elbow, reach, q1_near, lower, upper)

    def _solutions_ok(self, px: float, py: float, pz: float, thd: np.ndarray, elbow: str,
                      reach: str, lower: np.ndarray, upper: np.ndarray) -> np.ndarray:
        """Per approach in ``thd``: does the closed form reach the tip inside the limits?"""
        q1 = math.atan2(py, px) if reach == "front" else math.atan2(-py, -px)
        c1, s1 = math.cos(q1), math.sin(q1)
        cut = self.dh.cutter
        ct, st = np.cos(thd), np.sin(thd)
        tcp = np.stack([px - cut * c1 * ct, py - cut * s1 * ct, pz + cut * st], axis=-1)
        sol, ok = schunk.ik_batch(tcp, thd, elbow, reach, self.dh)  # type: ignore[arg-type]
        inside = np.all((sol[:, 1:4] >= lower[1:4]) & (sol[:, 1:4] <= upper[1:4]), axis=1)
        return ok & inside

    def closed_form(self, x: tuple[float, ...], elbow: str, reach: str, q1_near: float,
                    lower: np.ndarray, upper: np.ndarray) -> np.ndarray | None:
        """The configuration that puts the task at ``x`` exactly on this elbow branch
        ("up": q3 >= 0) and reach ("front"/"back"), q1 the turn nearest ``q1_near``;
        None when it does not exist or leaves [lower, upper]."""
        px, py, pz, thd, q5 = x
        if math.hypot(px, py) < 1e-9:
            return None                               # on the base axis: no azimuth
        q1 = math.atan2(py, px) if reach == "front" else math.atan2(-py, -px)
        c1, s1, ct = math.cos(q1), math.sin(q1), math.cos(thd)
        cut = self.dh.cutter
        tcp = np.array((px - cut * c1 * ct, py - cut * s1 * ct, pz + cut * math.sin(thd)))
        sol, ok = schunk.ik_batch(tcp, np.float64(thd), elbow, reach, self.dh)  # type: ignore[arg-type]
        if not bool(ok) or abs(_wrap(float(sol[0]) - q1)) > 1e-6:
            return None                               # the tcp crossed the base axis
        sol[0] = q1_near + _wrap(q1 - q1_near)
        sol[4] = q5
        if (elbow == "up" and sol[2] < 0.0) or (elbow == "down" and sol[2] > 0.0):
            return None
        if np.any(sol < lower) or np.any(sol > upper):
            return None
        return sol

    def dls_step(self, q: np.ndarray, x: tuple[float, ...], lambda2: float,
                 lower: np.ndarray, upper: np.ndarray, position: np.ndarray,
                 angles: np.ndarray) -> None:
        """One damped least-squares step from ``q`` toward the task ``x``, the position
        first: ``position`` (5,) gets the step of the cutter tip, dq1 = J⁺ e_p (J the tip's
        Jacobian from Pinocchio, damped by the constant :data:`POSITION_DAMPING`), and
        ``angles`` (5,) the step of (θd, q5) inside the null space N of J, dq2 = (A N)⁺
        (e_a − A dq1) (A the angle rows, damped by ``lambda2``). A joint the sum would take
        out of [lower, upper] is held at its bound and the others solved again."""
        m, ws = self.model, self._ws
        J6 = pin.computeFrameJacobian(m.pin, ws.data, m.to_pinocchio(q, ws.q_pin),
                                      self.frame, LOCAL_WORLD_ALIGNED)
        Jp = J6[:3]
        p = ws.data.oMf[self.frame].translation
        e1 = np.array((x[0] - p[0], x[1] - p[1], x[2] - p[2]))
        e2 = np.array((x[3] - float(q[1] + q[2] + q[3]), x[4] - float(q[4])))
        A2 = self._angle_rows
        free = self._free
        free[:] = True
        position[:] = 0.0
        angles[:] = 0.0
        ratio = self.position_measure(q) / POSITION_DAMPING
        lam_p2 = POSITION_DAMPING ** 2 * (1.0 - ratio * ratio) if ratio < 1.0 else 0.0
        lam_p2 = max(lam_p2, _LAMBDA2_FLOOR)
        lam_a2 = max(lambda2, _LAMBDA2_FLOOR)
        for _ in range(3):
            Jf, Af = Jp[:, free], A2[:, free]
            G = Jf @ Jf.T
            G.flat[::4] += lam_p2
            dq1 = Jf.T @ np.linalg.solve(G, e1)
            K = Jf @ Jf.T
            K.flat[::4] += NULL_DAMPING ** 2
            N = np.eye(Jf.shape[1]) - Jf.T @ np.linalg.solve(K, Jf)
            AN = Af @ N
            H = AN @ AN.T
            H.flat[::3] += lam_a2
            dq2 = AN.T @ np.linalg.solve(H, e2 - Af @ dq1)
            position[free] = dq1
            angles[free] = dq2
            null = self.null
            null[:] = 0.0
            null[np.ix_(free, free)] = N
            total = q + position + angles
            over = ((total < lower) | (total > upper)) & free
            if not over.any():
                return
            # hold those joints at their bound; what they give is no longer asked of the rest
            bound = np.clip(total, lower, upper) - q
            held = np.flatnonzero(over)
            share = np.abs(position[held]) / np.maximum(
                np.abs(position[held]) + np.abs(angles[held]), 1e-300)
            position[held] = bound[held] * share
            angles[held] = bound[held] - position[held]
            e1 = e1 - Jp[:, held] @ bound[held]
            e2 = e2 - A2[:, held] @ bound[held]
            free[held] = False
            if not free.any():
                return


def _largest_two(a00: float, a11: float, a22: float, a01: float, a02: float, a12: float
                 ) -> tuple[float, float]:
    """The two largest eigenvalues of a symmetric positive semi-definite 3×3 matrix (the
    trigonometric solution of its characteristic cubic)."""
    p1 = a01 * a01 + a02 * a02 + a12 * a12
    q = (a00 + a11 + a22) / 3.0
    b00, b11, b22 = a00 - q, a11 - q, a22 - q
    p2 = b00 * b00 + b11 * b11 + b22 * b22 + 2.0 * p1
    if p2 <= 0.0:
        return q, q                                   # a multiple of the identity
    p = math.sqrt(p2 / 6.0)
    det = (b00 * (b11 * b22 - a12 * a12) - a01 * (a01 * b22 - a12 * a02)
           + a02 * (a01 * a12 - b11 * a02)) / (p * p * p)
    half = max(-1.0, min(1.0, det / 2.0))
    phi = math.acos(half) / 3.0
    first = q + 2.0 * p * math.cos(phi)
    third = q + 2.0 * p * math.cos(phi + 2.0 * math.pi / 3.0)
    return first, 3.0 * q - first - third
