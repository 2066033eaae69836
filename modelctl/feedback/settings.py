"""``[feedback]`` of the teleoperation settings beside the URDF: force feedback, off by
default.

Defaults and their reasons:

- ``enabled = false``: a force on a person's hand is opt-in (``--feedback`` turns it on);
- ``max_force = 2.0`` N: JHU's Omni driver's clamp, under the Omni's nominal 3.3 N;
- ``max_rate = 40.0`` N/s: 2 N in 50 ms, no step (the device layer's ramp);
- ``timeout = 0.02`` s: the loop's stale-input bound; a force older than that is dropped;
- ``damping = 0.0`` N·s/m and ``passivity = true``: the passivity controller adds damping
  only when a fixture would generate energy;
- ``proxy_stiffness = 150.0`` N/m: dVRK's virtual-fixture spring, F = −k (goal − measured),
  here on the stylus displacement of what the guard refused;
- ``fixture_force = 1.0`` N at zero margin, rising linearly from ``influence = 0.03`` m
  (table, stations, self-collision) and ``influence_angle = 0.15`` rad (joint limits):
  felt a few centimetres before the guard's own margins stop the arm;
- ``rules``: the rules that push back (default: every rule but ``velocity``, whose "margin"
  is a speed, not a place).
"""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path
from typing import Any

from modelctl.config import _Table


@dataclass(frozen=True)
class FeedbackSettings:
    """Force feedback settings (SI units; see the module docstring)."""

    enabled: bool = False
    max_force: float = 2.0
    max_rate: float = 40.0
    timeout: float = 0.02
    damping: float = 0.0
    passivity: bool = True
    proxy_stiffness: float = 150.0
    fixture_force: float = 1.0
    influence: float = 0.03
    influence_angle: float = 0.15
    rules: tuple[str, ...] | None = None

    def renders(self, rule_name: str) -> bool:
        """Whether the rule ``rule_name`` pushes back."""
        if self.rules is not None:
            return rule_name in self.rules or (rule_name.startswith("station:")
                                               and "stations" in self.rules)
        return rule_name != "velocity"

    @classmethod
    def from_table(cls, data: dict[str, Any] | None, path: Path | None) -> FeedbackSettings:
        if not data:
            return cls()
        t = _Table(path or Path("<teleop settings>"), "feedback", data)
        rules = t.strings("rules") if "rules" in data else None
        out = cls(enabled=t.boolean("enabled", False),
                  max_force=t.number_or("max_force", 2.0, positive=True),
                  max_rate=t.number_or("max_rate", 40.0, positive=True),
                  timeout=t.number_or("timeout", 0.02, positive=True),
                  damping=t.number_or("damping", 0.0, minimum=0.0),
                  passivity=t.boolean("passivity", True),
                  proxy_stiffness=t.number_or("proxy_stiffness", 150.0, minimum=0.0),
                  fixture_force=t.number_or("fixture_force", 1.0, minimum=0.0),
                  influence=t.number_or("influence", 0.03, positive=True),
                  influence_angle=t.number_or("influence_angle", 0.15, positive=True),
                  rules=tuple(rules) if rules is not None else None)
        t.done()
        return out

    def limits(self, device_max: float | None = None) -> Any:
        """The device layer's :class:`hardware.masters.force.ForceLimits` of these settings
        (a ``max_force`` above the device's nominal maximum is an error there)."""
        from hardware.masters.force import OMNI_MAX_FORCE, ForceLimits

        return ForceLimits(max_force=self.max_force, device_max=device_max or OMNI_MAX_FORCE,
                           max_rate=self.max_rate, timeout=self.timeout, damping=self.damping,
                           passivity=self.passivity)
