"""The force of one cycle: the proxy for what the guard changed plus the fixtures.

:class:`FeedbackLaw` is built once per session from the guard's rules, the strategy and the
``[feedback]`` settings; :meth:`FeedbackLaw.compute` runs every cycle after the guard, on
the configuration sent (its own :class:`~modelctl.safety.state.SafetyState`, so the
guard's are untouched) and writes the force the loop hands the master (N, the Omni's device
frame). What is rendered, and how fast it may change, is the device layer's decision.
"""

from __future__ import annotations

from collections.abc import Sequence
from typing import Any

import numpy as np

from modelctl.feedback.fixtures import MarginFixtures
from modelctl.feedback.mapping import StylusMap
from modelctl.feedback.proxy import ProxyForce
from modelctl.feedback.settings import FeedbackSettings
from modelctl.model import RobotModel
from modelctl.safety.rules.base import Rule
from modelctl.safety.spheres import SphereModel
from modelctl.safety.state import SafetyState


class FeedbackLaw:
    """Proxy + fixtures (see the module docstring)."""

    def __init__(self, model: RobotModel, rules: Sequence[Rule], spheres: SphereModel | None,
                 point_frames: tuple[int, ...], strategy: Any, settings: FeedbackSettings,
                 n_master: int = 6) -> None:
        self.settings = settings
        self.state = SafetyState(model, spheres, point_frames)
        self.map = StylusMap(strategy, model.nv, n_master)
        self.proxy = ProxyForce(settings.proxy_stiffness, model.nv)
        self.fixtures = MarginFixtures(rules, settings, model.nv)
        #: the force of the last :meth:`compute`, N (a reused (3,) array)
        self.force = np.zeros(3)
        self.proxy_n = 0.0
        self.fixture_n = 0.0

    def warm_up(self, q: np.ndarray, dt: float) -> None:
        """Run the per-cycle paths once at ``q`` (every fixture's linearisation and box, the
        stylus map's products), so that the compiled kernels they call are compiled or
        loaded before the first deadline: a fresh install compiles them at their first
        use, which took 0.37-0.48 s in a session's first cycle near a boundary."""
        state = self.state.evaluate(q, q, dt)
        for fx in self.fixtures.fixtures:
            fx.rule.margin(state)
            fx.nearest_gradient(state)
        nv = len(q)
        self.map.direction(np.zeros(nv), np.zeros(3))
        self.map.displacement(np.zeros(nv), np.zeros(3))
        self.map.arm_motion(np.zeros(3), np.zeros(nv))
        self.force[:] = 0.0

    def compute(self, master: Any, slave: Any, q_asked: np.ndarray, q_sent: np.ndarray,
                intervened: bool, dt: float, margins: np.ndarray | None = None
                ) -> np.ndarray:
        """The force for this cycle (zero when the maps are unusable: a declining strategy,
        an armature near singular). ``margins``: the guard's margins of ``q_sent`` (one per
        rule) when the guard accepted it: then a cycle far from every boundary costs one
        comparison."""
        f = self.force
        f[:] = 0.0
        self.proxy_n = self.fixture_n = 0.0
        if not intervened and margins is not None and not self.fixtures.any_near(margins):
            return f
        if not self.map.update(master, slave):
            return f
        state = self.state.evaluate(q_sent, q_sent, dt)
        if intervened:
            self.proxy_n = self.proxy.add(q_asked, q_sent, self.map, f)
        self.fixture_n = self.fixtures.add(state, self.map, f)
        return f
