"""Repulsive virtual fixtures: the operator feels a rule's boundary before the guard stops
the arm.

For every rule that pushes back (``FeedbackSettings.renders``), at the configuration last
sent: when its margin m is below its influence distance D (``influence`` m for distances,
``influence_angle`` rad for the joint limits), a force of magnitude

    f = fixture_force · (1 − m / D)        (0 at m = D, ``fixture_force`` at m = 0)

acts on the stylus along the direction that grows the margin fastest
(:meth:`~.mapping.StylusMap.direction` of the margin's joint-space gradient), and only
along it: the fixture resists the motion that shrinks the margin and lets the operator move
freely along the boundary. The gradient is the rule's own linearisation (the Rule seam:
``bounds`` and ``linearize``, G Δq ≤ h with h the margin of each row): the row with the
smallest margin, g = −G_row. Each rule contributes at most one force; the device layer
clamps the sum.
"""

from __future__ import annotations

from collections.abc import Sequence

import numpy as np

from modelctl.feedback.mapping import StylusMap
from modelctl.feedback.settings import FeedbackSettings
from modelctl.safety.rules.base import Rule
from modelctl.safety.state import SafetyState

#: rules whose margins are angles (rad), not distances
ANGULAR_RULES = ("joint_limits",)


class _Fixture:
    """One rule's buffers, allocated once."""

    def __init__(self, rule: Rule, nv: int, influence: float) -> None:
        self.rule = rule
        self.influence = influence
        self.G = np.zeros((rule.rows, nv))
        self.h = np.zeros(rule.rows)
        self.lb = np.zeros(nv)
        self.ub = np.zeros(nv)
        self.gradient = np.zeros(nv)

    def nearest_gradient(self, state: SafetyState) -> bool:
        """The joint-space gradient of the row (or box side) with the smallest margin."""
        best = np.inf
        if self.rule.rows:
            self.rule.linearize(state, self.G, self.h, 0.0)
            k = int(np.argmin(self.h))
            best = float(self.h[k])
            np.negative(self.G[k], out=self.gradient)
        self.lb[:] = -np.inf
        self.ub[:] = np.inf
        self.rule.bounds(state, self.lb, self.ub, 0.0)
        # a box side's margin: ub_k (how far q_k may grow; growing q_k shrinks it) and -lb_k
        # (how far it may fall; falling shrinks it)
        k = int(np.argmin(self.ub))
        if self.ub[k] < best:
            best = float(self.ub[k])
            self.gradient[:] = 0.0
            self.gradient[k] = -1.0
        k = int(np.argmax(self.lb))
        if -self.lb[k] < best:
            best = float(-self.lb[k])
            self.gradient[:] = 0.0
            self.gradient[k] = 1.0
        return bool(np.isfinite(best))


class MarginFixtures:
    """The fixtures of ``rules`` (see the module docstring)."""

    def __init__(self, rules: Sequence[Rule], settings: FeedbackSettings, nv: int) -> None:
        self.settings = settings
        self.fixtures = [
            _Fixture(r, nv, settings.influence_angle if r.name in ANGULAR_RULES
                     else settings.influence)
            for r in rules if settings.renders(r.name)]
        #: the fixtures' places in ``rules`` and their influence distances, to tell from a
        #: verdict's margins (one per rule, in that order) whether any fixture acts
        self.index = np.array([k for k, r in enumerate(rules) if settings.renders(r.name)],
                              dtype=int)
        self.influence = np.array([fx.influence for fx in self.fixtures])
        self._near = np.zeros(len(self.fixtures))
        self._dir = np.zeros(3)
        #: the rule that pushed hardest in the last :meth:`add` ("" if none)
        self.strongest = ""

    def any_near(self, margins: np.ndarray) -> bool:
        """Whether any fixture's rule has its margin (``margins``: one per rule of the
        guard, in order) below its influence distance."""
        if not len(self.index):
            return False
        np.take(margins, self.index, out=self._near)
        return bool((self._near < self.influence).any())

    def add(self, state: SafetyState, smap: StylusMap, out: np.ndarray) -> float:
        """Add every fixture's force at ``state`` to ``out`` (N); the largest magnitude."""
        top = 0.0
        self.strongest = ""
        for fx in self.fixtures:
            m = fx.rule.margin(state)
            if not m < fx.influence:
                continue
            f = self.settings.fixture_force * min(1.0, max(0.0, 1.0 - m / fx.influence))
            if f <= 0.0 or not fx.nearest_gradient(state):
                continue
            if smap.direction(fx.gradient, self._dir) <= 0.0:
                continue
            out += f * self._dir
            if f > top:
                top, self.strongest = f, fx.rule.name
        return top
