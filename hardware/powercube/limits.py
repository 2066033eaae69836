"""Host-side limits of the PowerCube modules, and the checks made before a value is encoded.

The modules' own limits are read, never rewritten (writing them to PRL modules caused
errors, protocol reference §9.5): the driver keeps its limits on the host, the module's
intersected with the configured ones and, for a gripper, with the 1.0 … 60.0 mm opening of
thesis Appendix 1. Target positions outside them are refused, never clamped; ramp
velocities and accelerations are clamped to the limit (the caller logs and counts it).
Pure functions: nothing here touches a bus or a driver.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

from .errors import CommandError, GripperLimitError, LimitError

#: Gripper total opening range, m (thesis Appendix 1: max 60.0 mm, real minimum 1.0 mm).
GRIPPER_MIN_M = 0.001
GRIPPER_MAX_M = 0.060


@dataclass(frozen=True)
class Limits:
    """Position (rad or m), velocity and acceleration limits of one module."""

    min_pos: float
    max_pos: float
    max_vel: float
    max_acc: float

    def intersect(self, other: Limits) -> Limits:
        """The tighter of both (positive velocity/acceleration bounds only)."""
        def tighter(a: float, b: float) -> float:
            return min(a, b) if a > 0 and b > 0 else max(a, b)
        return Limits(max(self.min_pos, other.min_pos), min(self.max_pos, other.max_pos),
                      tighter(self.max_vel, other.max_vel), tighter(self.max_acc, other.max_acc))


#: The gripper's opening range as limits (no velocity or acceleration bound).
GRIPPER_LIMITS = Limits(GRIPPER_MIN_M, GRIPPER_MAX_M, 0.0, 0.0)


def host_limits(module: int, module_limits: Limits, configured: Limits | None, *,
                gripper: bool) -> Limits:
    """The limits the driver enforces on ``module``: its own, intersected with the
    ``configured`` host limits and, for a gripper, with its opening range. An empty position
    range is a configuration error."""
    lim = module_limits
    if configured is not None:
        lim = lim.intersect(configured)
    if gripper:
        lim = lim.intersect(GRIPPER_LIMITS)
    if lim.min_pos > lim.max_pos:
        raise CommandError(
            f"module {module}: host limits [{lim.min_pos}, {lim.max_pos}] are empty after "
            "intersecting with the module's own limits; fix the configured limits")
    return lim


def check_position(module: int, pos: float, lim: Limits, *, gripper: bool) -> float:
    """``pos`` as a float if it lies inside ``lim`` (refused, not clamped); a gripper
    opening outside 1.0 … 60.0 mm raises :class:`GripperLimitError`."""
    value = float(pos)
    if not math.isfinite(value):
        raise CommandError(f"module {module}: target position {pos!r} is not finite")
    if gripper:
        if value < GRIPPER_MIN_M or value > GRIPPER_MAX_M or not (
                lim.min_pos <= value <= lim.max_pos):
            raise GripperLimitError(
                f"gripper (module {module}) opening {value * 1e3:.2f} mm refused before "
                f"sending: allowed {max(lim.min_pos, GRIPPER_MIN_M) * 1e3:.1f} … "
                f"{min(lim.max_pos, GRIPPER_MAX_M) * 1e3:.1f} mm (below 1.0 mm the "
                "gripper errors and may need a power cycle, thesis Appendix 1)")
    elif not lim.min_pos <= value <= lim.max_pos:
        raise LimitError(f"module {module}: target {value:.4f} outside the limits "
                         f"[{lim.min_pos:.4f}, {lim.max_pos:.4f}]; nothing was sent")
    return value


def clamp(module: int, value: float, bound: float, what: str) -> tuple[float, bool]:
    """``value`` clamped to ``±bound`` (no bound when ``bound <= 0``) and whether it was;
    a non-finite value is refused."""
    v = float(value)
    if not math.isfinite(v):
        raise CommandError(f"module {module}: {what} {value!r} is not finite")
    if bound > 0 and abs(v) > bound:
        return math.copysign(bound, v), True
    return v, False


def check_step(module: int, target: float, here: float, t: float, max_vel: float) -> None:
    """A step from ``here`` to ``target`` in ``t`` s must not need more than ``max_vel``
    (no check when ``max_vel <= 0``)."""
    if max_vel > 0 and abs(target - here) > max_vel * t * 1.0001:
        raise LimitError(f"module {module}: step of {target - here:+.4f} in {t} s "
                         f"exceeds the velocity limit {max_vel}")
