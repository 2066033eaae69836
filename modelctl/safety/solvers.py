"""QP solvers for the projection, set up once and updated every cycle.

The problem has a fixed shape: n variables (the step dq), box bounds lb <= dq <= ub and
m inequality rows G dq <= h, objective 1/2 dq^T diag(w) dq + c^T dq. Only the numbers
change between cycles, so a solver is built once for (n, m) and then updated:

- ``active_set`` (default: the fastest, and exact; see docs/performance.md): the compiled
  primal active-set method of :func:`.kernels.active_set_qp`, one call without any
  solver interface, started from dq = 0 (feasible whenever q_prev is safe); problems it
  cannot start or finish go to DAQP.
- ``daqp``: DAQP's own ``daqp.Model``, set up once, then updated and solved each
  cycle. It is a dual active-set method: for 5 variables and about 30 rows it
  finishes in a few iterations with an exact (not approximate) active set. Each solve
  starts from an empty active set: warm-starting from the last cycle's set was seen to
  return "solved" for an infeasible problem after the bounds changed.
- ``osqp``: OSQP's own interface, set up once with the full dense sparsity pattern of
  [I; G]; each cycle updates q, l, u and the values of A, and warm-starts from the last
  solution. Its default tolerance (1e-3) would overshoot limits by about 1e-4, so the
  tolerances are tightened and the solution polished.
- ``proxqp``: ProxSuite's dense ProxQP with box constraints, initialised once, then
  updated.
- any other name qpsolvers knows (``quadprog``, ``clarabel``, ...): solved through
  ``qpsolvers.solve_qp`` on preallocated arrays (those solvers have no persistent state
  to keep).

Every answer is checked against the problem it solves (:meth:`QPSolver.solve` returns
None when it violates a bound or a row by more than 100 times the tolerance), and the
guard still checks the resulting configuration exactly.
"""

from __future__ import annotations

from abc import ABC, abstractmethod

import numpy as np
import qpsolvers
import scipy.sparse as sp

from modelctl.errors import ConfigError
from modelctl.safety import kernels


class QPSolver(ABC):
    """min 1/2 x^T diag(w) x + c^T x  s.t.  G x <= h,  lb <= x <= ub."""

    name = "qp"

    def __init__(self, n: int, m: int, tolerance: float) -> None:
        self.n, self.m, self.tolerance = n, m, tolerance
        #: why the last solve failed ("" after a success)
        self.failure = ""

    def solve(self, w: np.ndarray, c: np.ndarray, G: np.ndarray, h: np.ndarray,
              lb: np.ndarray, ub: np.ndarray) -> np.ndarray | None:
        """The minimiser, or None (and :attr:`failure` says why)."""
        x = self._solve(w, c, G, h, lb, ub)
        if x is None:
            return None
        if not kernels.all_finite(x):
            self.failure = f"{self.name}: returned a non-finite solution"
            return None
        worst = kernels.violation(x, G, h, lb, ub)
        if worst > 100.0 * self.tolerance:
            self.failure = f"{self.name}: its solution violates a constraint by {worst:.2e}"
            return None
        self.failure = ""
        return x

    @abstractmethod
    def _solve(self, w: np.ndarray, c: np.ndarray, G: np.ndarray, h: np.ndarray,
               lb: np.ndarray, ub: np.ndarray) -> np.ndarray | None:
        """The solver's own answer, or None with :attr:`failure` set."""


#: DAQP's exit flags (daqp's documentation), for messages
_DAQP_EXIT = {-1: "primal infeasible", -2: "cycling detected", -3: "unbounded",
              -4: "iteration limit reached", -5: "non-convex problem",
              -6: "initial active set overdetermined"}


class DAQPSolver(QPSolver):
    name = "daqp"

    def __init__(self, n: int, m: int, tolerance: float) -> None:
        super().__init__(n, m, tolerance)
        import daqp

        self._H = np.eye(n)
        self._w = np.ones(n)
        # DAQP's bounds: the first n entries are the box on x, the rest the rows of A
        self._bu = np.full(n + m, 1e30)
        self._bl = np.full(n + m, -1e30)
        self._sense = np.zeros(n + m, dtype=np.int32)
        self._A = np.zeros((m, n))
        self._model = daqp.Model()
        self._set_up = False
        self._tol = tolerance

    def _solve(self, w, c, G, h, lb, ub):
        n = self.n
        np.minimum(ub, 1e30, out=self._bu[:n])          # DAQP wants finite bounds
        np.maximum(lb, -1e30, out=self._bl[:n])
        self._bu[n:] = h
        self._sense[:] = 0                           # cold start: see the module docstring
        if not self._set_up:
            np.fill_diagonal(self._H, w)
            self._w[:] = w
            self._A[:] = G
            exit_flag, _ = self._model.setup(self._H, c, self._A, self._bu, self._bl,
                                             self._sense)
            if exit_flag < 0:
                self.failure = f"DAQP: set-up failed ({_DAQP_EXIT.get(exit_flag, exit_flag)})"
                return None
            settings = self._model.settings
            settings["primal_tol"] = self._tol
            self._model.settings = settings
            self._set_up = True
        elif not np.array_equal(w, self._w):
            self._w[:] = w
            np.fill_diagonal(self._H, w)
            self._model.update(H=self._H, f=c, A=G, bupper=self._bu, blower=self._bl,
                               sense=self._sense)
        else:
            self._model.update(f=c, A=G, bupper=self._bu, blower=self._bl, sense=self._sense)
        x, _, exit_flag, _ = self._model.solve()
        if exit_flag < 1:
            self.failure = f"DAQP: {_DAQP_EXIT.get(exit_flag, f'exit flag {exit_flag}')}"
            return None
        return x


class ActiveSetSolver(QPSolver):
    """The compiled primal active-set method of :func:`.kernels.active_set_qp`.

    No Python solver interface in the loop: one compiled call. It starts from dq = 0,
    which is feasible whenever the base configuration is safe (the projection's rows never
    exclude it then); when it is not, or the method hits its iteration limit, the problem
    goes to DAQP instead.
    """

    name = "active_set"

    def __init__(self, n: int, m: int, tolerance: float) -> None:
        super().__init__(n, m, tolerance)
        self._A = np.zeros((4 * n + m, n))
        self._work = np.zeros(10 * n + m)
        self._x = np.zeros(n)
        #: iterations of the last solve (0 when it went to the fallback)
        self.iterations = 0
        self._fallback: QPSolver | None = None
        #: solves that went to the fallback (for the benchmark and the tests)
        self.fallbacks = 0

    def _solve(self, w, c, G, h, lb, ub):
        status = kernels.active_set_qp(w, c, G, h, lb, ub, self._A, self._work, self._x)
        if status > 0:
            self.iterations = status
            return self._x
        self.iterations = 0
        self.fallbacks += 1
        if self._fallback is None:
            self._fallback = DAQPSolver(self.n, self.m, self.tolerance)
        x = self._fallback._solve(w, c, G, h, lb, ub)
        self.failure = self._fallback.failure
        return x


class OSQPSolver(QPSolver):
    name = "osqp"

    def __init__(self, n: int, m: int, tolerance: float) -> None:
        super().__init__(n, m, tolerance)
        import osqp

        self._osqp = osqp
        rows = n + m
        # A = [I; G] stored with every entry (column-major), so its values can be updated
        pattern = sp.csc_matrix(np.ones((rows, n)))
        self._A = np.zeros((rows, n))
        self._A[:n] = np.eye(n)
        self._P = sp.csc_matrix(sp.diags(np.ones(n)))
        self._w = np.ones(n)
        self._l = np.full(rows, -np.inf)
        self._u = np.full(rows, np.inf)
        self._solver = osqp.OSQP()
        self._solver.setup(self._P, np.zeros(n), pattern, self._l, self._u, verbose=False,
                           eps_abs=tolerance, eps_rel=tolerance, polishing=True,
                           warm_starting=True, max_iter=4000)
        self._solved = self._osqp.SolverStatus.OSQP_SOLVED

    def _solve(self, w, c, G, h, lb, ub):
        self._A[self.n:] = G
        self._l[: self.n], self._u[: self.n] = lb, ub
        self._u[self.n:] = h
        if not np.array_equal(w, self._w):       # the weights rarely change: keep P factored
            self._w[:] = w
            self._solver.update(Px=w)
        self._solver.update(q=c, l=self._l, u=self._u, Ax=self._A.ravel(order="F"))
        result = self._solver.solve(raise_error=False)
        if result.info.status_val != self._solved:
            self.failure = f"OSQP: {result.info.status}"
            return None
        self.failure = ""
        return result.x


class ProxQPSolver(QPSolver):
    name = "proxqp"

    def __init__(self, n: int, m: int, tolerance: float) -> None:
        super().__init__(n, m, tolerance)
        from proxsuite import proxqp

        self._qp = proxqp.dense.QP(n, 0, m, True)
        self._qp.settings.eps_abs = tolerance
        self._qp.settings.eps_rel = 0.0
        self._qp.settings.verbose = False
        self._qp.settings.initial_guess = proxqp.InitialGuess.WARM_START_WITH_PREVIOUS_RESULT
        self._solved = proxqp.QPSolverOutput.PROXQP_SOLVED
        self._initialised = False
        self._H = np.zeros((n, n))
        self._w = np.ones(n)
        self._lo = np.full(m, -1e20)

    def _solve(self, w, c, G, h, lb, ub):
        if self._initialised and np.array_equal(w, self._w):
            self._qp.update(g=c, C=G, u=h, l=self._lo, l_box=lb, u_box=ub)
        elif self._initialised:
            self._w[:] = w
            np.fill_diagonal(self._H, w)
            self._qp.update(H=self._H, g=c, C=G, u=h, l=self._lo, l_box=lb, u_box=ub)
        else:
            self._w[:] = w
            np.fill_diagonal(self._H, w)
            self._qp.init(self._H, c, None, None, G, self._lo, h, lb, ub)
            self._initialised = True
        self._qp.solve()
        if self._qp.results.info.status != self._solved:
            self.failure = f"ProxQP: {self._qp.results.info.status}"
            return None
        self.failure = ""
        return self._qp.results.x.copy()


class QpsolversSolver(QPSolver):
    """Any solver of qpsolvers, called on arrays allocated once."""

    def __init__(self, name: str, n: int, m: int, tolerance: float) -> None:
        super().__init__(n, m, tolerance)
        self.name = name
        self._P = np.zeros((n, n))

    def _solve(self, w, c, G, h, lb, ub):
        np.fill_diagonal(self._P, w)
        try:
            x = qpsolvers.solve_qp(self._P, c, G if self.m else None, h if self.m else None,
                                   lb=lb, ub=ub, solver=self.name)
        except Exception as exc:  # a solver's own error is a failed solve, not a crash
            self.failure = f"{self.name}: {type(exc).__name__}: {exc}"
            return None
        if x is None:
            self.failure = f"{self.name}: no solution (infeasible or not converged)"
            return None
        self.failure = ""
        return x


def make_solver(name: str, n: int, m: int, tolerance: float = 1e-7) -> QPSolver:
    """The solver called ``name``, set up for n variables and m rows."""
    if name == ActiveSetSolver.name:
        return ActiveSetSolver(n, m, tolerance)
    available = set(qpsolvers.available_solvers)
    if name not in available:
        names = ", ".join(sorted(available | {ActiveSetSolver.name}))
        raise ConfigError(f"QP solver '{name}' is not installed; installed: {names} "
                          "(pip install modelctl[solvers] adds proxqp)")
    if name == "osqp":
        return OSQPSolver(n, m, tolerance)
    if name == "proxqp":
        return ProxQPSolver(n, m, tolerance)
    if name == "daqp":
        return DAQPSolver(n, m, tolerance)
    return QpsolversSolver(name, n, m, tolerance)
