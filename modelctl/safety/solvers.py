"""QP solvers for the projection, set up once and updated every cycle.

The problem has a fixed shape: n variables (the step dq), box bounds lb <= dq <= ub and
m inequality rows G dq <= h, objective 1/2 dq^T diag(w) dq + c^T dq. Only the numbers
change between cycles, so a solver is built once for (n, m) and then updated:

- ``osqp`` (default, the design card): OSQP's own interface, set up once with the full
  dense sparsity pattern of [I; G]; each cycle updates q, l, u and the values of A, and
  warm-starts from the last solution. Its default tolerance (1e-3) would overshoot limits
  by about 1e-4, so the tolerances are tightened and the solution polished; the guard
  still checks every result exactly.
- ``proxqp``: ProxSuite's dense ProxQP with box constraints, initialised once, then
  updated.
- any other name qpsolvers knows (``daqp``, ``quadprog``, ...): solved through
  ``qpsolvers.solve_qp`` on preallocated arrays (those solvers have no persistent state
  to keep).
"""

from __future__ import annotations

from abc import ABC, abstractmethod

import numpy as np
import qpsolvers
import scipy.sparse as sp

from modelctl.errors import ConfigError


class QPSolver(ABC):
    """min 1/2 x^T diag(w) x + c^T x  s.t.  G x <= h,  lb <= x <= ub."""

    name = "qp"

    def __init__(self, n: int, m: int, tolerance: float) -> None:
        self.n, self.m, self.tolerance = n, m, tolerance
        #: why the last solve failed ("" after a success)
        self.failure = ""

    @abstractmethod
    def solve(self, w: np.ndarray, c: np.ndarray, G: np.ndarray, h: np.ndarray,
              lb: np.ndarray, ub: np.ndarray) -> np.ndarray | None:
        """The minimiser, or None (and :attr:`failure` says why)."""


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

    def solve(self, w, c, G, h, lb, ub):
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
        self._lo = np.full(m, -1e20)

    def solve(self, w, c, G, h, lb, ub):
        np.fill_diagonal(self._H, w)
        if self._initialised:
            self._qp.update(H=self._H, g=c, C=G, u=h, l=self._lo, l_box=lb, u_box=ub)
        else:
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

    def solve(self, w, c, G, h, lb, ub):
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
    available = set(qpsolvers.available_solvers)
    if name not in available:
        raise ConfigError(f"QP solver '{name}' is not installed; installed: "
                          f"{', '.join(sorted(available))} (pip install modelctl[solvers] "
                          "adds daqp and proxqp)")
    if name == "osqp":
        return OSQPSolver(n, m, tolerance)
    if name == "proxqp":
        return ProxQPSolver(n, m, tolerance)
    return QpsolversSolver(name, n, m, tolerance)
