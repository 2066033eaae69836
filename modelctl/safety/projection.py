"""Projection of an unsafe command onto the safe set (the optional QP layer).

Instead of dropping an unsafe command (the thesis freezes the arm), solve

    min_dq  || q_prev + dq - q_cmd ||^2_W   s.t.  every rule's  lb <= dq <= ub,  G dq <= h

with the rules linearised around the previous safe configuration q_prev. The problem's
shape is fixed when the guard is built (each rule has a fixed number of rows), so one
solver is set up once and updated every cycle (:mod:`.solvers`). The result is not
trusted: the guard checks q_prev + dq exactly before sending it.
"""

from __future__ import annotations

import numpy as np

from modelctl.errors import ConfigError
from modelctl.safety.rules.base import Rule
from modelctl.safety.settings import GuardSettings
from modelctl.safety.solvers import QPSolver, make_solver
from modelctl.safety.state import SafetyState


class Projection:
    """One QP, built once for the rules, solved every cycle."""

    def __init__(self, nv: int, rules: tuple[Rule, ...], settings: GuardSettings,
                 joint_names: tuple[str, ...]) -> None:
        self.rules = rules
        self.tighten = settings.tighten
        self.joint_names = joint_names
        if settings.weights and len(settings.weights) != nv:
            raise ConfigError(f"[guard] weights has {len(settings.weights)} values; the arm "
                              f"has {nv} joints ({', '.join(joint_names)})")
        self.w = np.array(settings.weights) if settings.weights else np.ones(nv)
        self.m = sum(r.rows for r in rules)
        self.solver: QPSolver = make_solver(settings.solver, nv, self.m, settings.tolerance)
        self.G = np.zeros((self.m, nv))
        self.h = np.zeros(self.m)
        self.lb = np.empty(nv)
        self.ub = np.empty(nv)
        self.c = np.empty(nv)
        self.failure = ""
        #: box bounds are shrunk by this much so that a solution on a bound, within the
        #: solver's tolerance, still passes the exact check
        self.box_shrink = 10.0 * settings.tolerance

    def step(self, prev: SafetyState, q_cmd: np.ndarray) -> np.ndarray | None:
        """The step dq from ``prev.q`` toward ``q_cmd``, or None (:attr:`failure` says why)."""
        self.lb.fill(-np.inf)
        self.ub.fill(np.inf)
        row = 0
        for rule in self.rules:
            rule.bounds(prev, self.lb, self.ub, self.tighten)
            if rule.rows:
                rule.linearize(prev, self.G[row: row + rule.rows], self.h[row: row + rule.rows],
                               self.tighten)
                row += rule.rows
        self.lb += self.box_shrink
        self.ub -= self.box_shrink
        empty = self.lb > self.ub
        if np.any(empty):
            k = int(np.argmax(empty))
            self.failure = (f"no step keeps {self.joint_names[k]} inside its limits this cycle "
                            f"(needs {self.lb[k]:.4f} .. {self.ub[k]:.4f} rad): it starts "
                            "outside a limit; move it back slowly or reset")
            return None
        np.subtract(q_cmd, prev.q, out=self.c)
        np.multiply(self.c, -self.w, out=self.c)
        dq = self.solver.solve(self.w, self.c, self.G, self.h, self.lb, self.ub)
        if dq is None or not np.all(np.isfinite(dq)):
            self.failure = self.solver.failure or "the solver returned a non-finite step"
            return None
        self.failure = ""
        return dq
