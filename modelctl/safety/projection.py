"""Projection of an unsafe command onto the safe set (the optional QP layer).

Instead of dropping an unsafe command (the thesis freezes the arm), solve

    min_dq  || q_prev + dq - q_target ||^2_W   s.t.  every rule's  lb <= dq <= ub,  G dq <= h

with the rules linearised around the previous safe configuration q_prev. The problem's
shape is fixed when the guard is built (each rule has a fixed number of rows), so one
solver is set up once and updated every cycle (:mod:`.solvers`). The result is not
trusted: the guard checks q_prev + dq exactly before sending it.

Three choices keep the guard from freezing where the arm could move:

- The box rules (joint limits, velocity) are linear in dq, so their boxes are exact; they
  are shrunk only by the solver's tolerance, never past dq = 0.
- The command is first clipped into the box (``q_target``): for a diagonal W that is the
  exact projection onto the box, cheaper than any solve, and a far command (a jump
  across the workspace) becomes a well-conditioned problem near q_prev.
- Rows are tightened by ``[guard] tighten`` (reserve against linearisation error), but
  from a safe q_prev by no more than each row's margin there (:func:`.kernels.soften_rows`),
  so dq = 0 is always feasible: the QP fails only if its solver does. This is generic over
  rules: each rule writes its rows with ``tighten = 0`` (h = its margin) and the
  projection applies the tightening.
"""

from __future__ import annotations

import numpy as np

from modelctl.errors import ConfigError
from modelctl.safety import kernels
from modelctl.safety.rules.base import Rule
from modelctl.safety.settings import GuardSettings
from modelctl.safety.solvers import QPSolver, make_solver
from modelctl.safety.state import SafetyState


class Projection:
    """One QP, built once for the rules, solved every cycle."""

    def __init__(self, nv: int, rules: tuple[Rule, ...], settings: GuardSettings,
                 joint_names: tuple[str, ...]) -> None:
        self.rules = rules
        self.row_rules = tuple(r for r in rules if r.rows)
        #: rules whose bounds() is their own (the base class's adds nothing)
        self.box_rules = tuple(r for r in rules if type(r).bounds is not Rule.bounds)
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
        self._G_rows = []
        row = 0
        for rule in self.row_rules:
            self._G_rows.append((rule, self.G[row: row + rule.rows], self.h[row: row + rule.rows]))
            row += rule.rows
        self.lb = np.empty(nv)
        self.ub = np.empty(nv)
        self.c = np.empty(nv)
        #: the command clipped into the box (:meth:`prepare`)
        self.target = np.empty(nv)
        #: whether :meth:`prepare` changed the command
        self.clipped = False
        self.failure = ""
        #: box bounds are shrunk by this much so that a solution on a bound, within the
        #: solver's tolerance, still passes the exact check
        self.box_shrink = 10.0 * settings.tolerance

    def prepare(self, prev: SafetyState, q_cmd: np.ndarray) -> bool:
        """The rules' box around ``prev.q`` and the command clipped into it (:attr:`target`).

        False (and :attr:`failure` says why) when the box is empty: a joint starts
        outside its limits by more than one cycle's motion can mend.
        """
        self.lb[:] = -np.inf
        self.ub[:] = np.inf
        for rule in self.box_rules:
            rule.bounds(prev, self.lb, self.ub, 0.0)
        k = kernels.shrink_box(self.lb, self.ub, self.box_shrink)
        if k >= 0:
            self.failure = (f"no step keeps {self.joint_names[k]} inside its limits this cycle "
                            f"(needs {self.lb[k]:.4f} .. {self.ub[k]:.4f} rad): it starts "
                            "outside a limit; move it back slowly or reset")
            return False
        self.clipped = kernels.clip_into(q_cmd, prev.q, self.lb, self.ub, self.target)
        return True

    def linearize(self, prev: SafetyState, prev_safe: bool) -> None:
        """The rows G dq <= h of every rule around ``prev.q``, tightened (module docstring)."""
        for rule, G, h in self._G_rows:
            rule.linearize(prev, G, h, 0.0)
        kernels.soften_rows(self.h, self.tighten, prev_safe)

    def solve(self, prev: SafetyState, prev_safe: bool) -> np.ndarray | None:
        """The step dq from ``prev.q`` toward :attr:`target` (after :meth:`prepare`), or None.

        ``prev_safe``: every rule accepts ``prev.q``; the rows then never exclude dq = 0.
        """
        self.linearize(prev, prev_safe)
        kernels.weighted_pull(self.target, prev.q, self.w, self.c)
        dq = self.solver.solve(self.w, self.c, self.G, self.h, self.lb, self.ub)
        if dq is None:
            self.failure = f"QP solver failed ({self.solver.failure})"
            if not prev_safe:
                self.failure += "; the previous configuration itself violates a rule"
            return None
        self.failure = ""
        return dq

    def step(self, prev: SafetyState, q_cmd: np.ndarray, prev_safe: bool = True
             ) -> np.ndarray | None:
        """:meth:`prepare` then :meth:`solve`: the step toward ``q_cmd``, or None."""
        if not self.prepare(prev, q_cmd):
            return None
        return self.solve(prev, prev_safe)
