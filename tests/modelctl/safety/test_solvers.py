"""The compiled active-set QP against an independent optimality check (KKT by NNLS)."""

from __future__ import annotations

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st
from scipy.optimize import nnls

from modelctl.safety.solvers import ActiveSetSolver, make_solver

N, M = 5, 12


def _kkt_residual(x, w, c, G, h, lb, ub) -> float:
    """Smallest |W x + c + A_act^T lam| over lam >= 0 (A_act: rows active at x)."""
    rows = [G[r] for r in range(len(h)) if G[r] @ x >= h[r] - 1e-9]
    rows += [np.eye(N)[k] for k in range(N) if x[k] >= ub[k] - 1e-9]
    rows += [-np.eye(N)[k] for k in range(N) if x[k] <= lb[k] + 1e-9]
    grad = w * x + c
    if not rows:
        return float(np.abs(grad).max())
    _, residual = nnls(np.array(rows).T, -grad)
    return float(residual)


problems = st.builds(
    lambda seed, wide, scale: (np.random.default_rng(seed), wide, scale),
    st.integers(0, 2**32 - 1), st.booleans(), st.sampled_from([1e-3, 0.1, 3.0]))


@settings(max_examples=300)
@given(problem=problems)
def test_active_set_solutions_are_feasible_and_optimal(problem):
    rng, wide, scale = problem
    w = rng.uniform(0.5, 3.0, N) if wide else np.ones(N)
    G = rng.normal(size=(M, N)) * (rng.random((M, 1)) < 0.8)
    h = np.abs(rng.normal(size=M)) * 0.01 * (rng.random(M) < 0.6)   # dq = 0 feasible
    step = rng.uniform(0.001, 0.5, N)
    lb, ub = -step, step
    c = -w * rng.normal(size=N) * scale
    solver = make_solver("active_set", N, M, 1e-7)
    x = solver.solve(w, c, G, h, lb, ub)
    assert x is not None and solver.fallbacks == 0, solver.failure
    assert np.all(G @ x <= h + 1e-12) and np.all(x <= ub + 1e-12) and np.all(x >= lb - 1e-12)
    assert _kkt_residual(x, w, c, G, h, lb, ub) < 1e-8 * (1 + np.abs(c).max())


def test_an_infeasible_start_goes_to_daqp():
    solver = ActiveSetSolver(N, 1, 1e-7)
    G = np.array([[1.0, 0, 0, 0, 0]])
    x = solver.solve(np.ones(N), np.zeros(N), G, np.array([-0.1]), -np.ones(N), np.ones(N))
    assert solver.fallbacks == 1
    assert x is not None and x[0] == pytest.approx(-0.1, abs=1e-6)
    x = solver.solve(np.ones(N), np.zeros(N), G, np.array([-2.0]), -np.ones(N), np.ones(N))
    assert x is None and "daqp" in solver.failure.lower()
