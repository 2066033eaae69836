"""The safety of a haptic master's force output, enforced in the device layer.

The loop asks for a force (``request``); only :class:`ForceOutput` decides what the device
renders, at every servo tick (``tick``, 1 kHz on the Omni), so that no loop, network or
strategy can bypass it. What it enforces (issue 19):

- **norm clamp**: ‖F‖ ≤ ``max_force`` (default 2.0 N, JHU's Omni driver), keeping the
  direction; ``max_force`` itself never above the device's nominal maximum
  (``HD_NOMINAL_MAX_FORCE``, 3.3 N for the Omni);
- **no step**: the rendered force, damping included, changes by at most ``max_rate`` N/s
  (default 40 N/s: 2 N in 50 ms), as OpenHaptics' ``HD_FORCE_RAMPING`` does at enable;
- **zero** at once (the next tick, no ramp: stopping a push is never unsafe) when the
  newest request is older than ``timeout`` (default 20 ms, the loop's stale-input bound),
  while the deadman is released, after a halt or a device error (:meth:`stop`, latched
  until :meth:`resume`) and on close;
- **passivity**: a stiff fixture rendered at the loop's 100 Hz through a compliant hand can
  put more energy into the hand than the hand put into it, and oscillate. A passivity
  observer/controller (Hannaford & Ryu 2002) sums the energy the device has taken from the
  hand, E = −∑ F·v Δt (v the stylus velocity); when E turns negative (the device has
  generated energy), it adds exactly the damping, α = −E / (Δt ‖v‖²) along −v, that
  dissipates the excess in that tick, then clamps again. Plus an always-on viscous
  ``damping`` (N·s/m, default 0).

All in SI units (N, m, s), in the device frame of the stylus tip (OpenHaptics: x right,
y up, z toward the user). ``request`` may come from any thread; ``tick`` from the servo
thread. The clock is the caller's (``now`` passed in).
"""

from __future__ import annotations

import math
import threading
from dataclasses import dataclass

import numpy as np

#: the Omni's nominal maximum force, N (device-facts §4: HD_NOMINAL_MAX_FORCE ≈ 3.3 N)
OMNI_MAX_FORCE = 3.3


@dataclass(frozen=True)
class ForceLimits:
    """The bounds :class:`ForceOutput` enforces (see the module docstring)."""

    max_force: float = 2.0
    device_max: float = OMNI_MAX_FORCE
    max_rate: float = 40.0
    timeout: float = 0.02
    damping: float = 0.0
    passivity: bool = True

    def __post_init__(self) -> None:
        for name in ("max_force", "device_max", "max_rate", "timeout"):
            v = getattr(self, name)
            if not (isinstance(v, int | float) and math.isfinite(v) and v > 0):
                raise ValueError(f"force limit {name} = {v!r} must be a positive number")
        if self.max_force > self.device_max:
            raise ValueError(f"max_force {self.max_force:g} N is above the device's nominal "
                             f"maximum {self.device_max:g} N; give at most {self.device_max:g}")
        if not (math.isfinite(self.damping) and self.damping >= 0):
            raise ValueError(f"damping {self.damping!r} N·s/m must be >= 0")


class ForceOutput:
    """The force a device renders, tick by tick, within :class:`ForceLimits`."""

    def __init__(self, limits: ForceLimits | None = None) -> None:
        self.limits = limits or ForceLimits()
        self._lock = threading.Lock()
        self._asked = np.zeros(3)
        self._asked_t = -math.inf
        self._stopped: str | None = None
        self._out = np.zeros(3)
        self._target = np.zeros(3)
        self._last_tick: float | None = None
        #: energy the device has taken from the hand so far (J; negative: it generated)
        self.energy = 0.0
        #: why the last tick rendered zero ("" when it rendered a force)
        self.zero_reason = "no request yet"
        self.ticks = 0

    # -- the loop's side ---------------------------------------------------------------------

    def request(self, force: np.ndarray, t: float) -> None:
        """The newest force the loop asks for, N, taken at time ``t`` (the servo's clock)."""
        f = np.asarray(force, dtype=float)
        if f.shape != (3,) or not np.isfinite(f).all():
            self.stop(f"a force request that is not three finite numbers: {f.tolist()}")
            return
        with self._lock:
            self._asked[:] = f
            self._asked_t = float(t)

    def stop(self, reason: str) -> None:
        """Zero from the next tick on, until :meth:`resume` (a halt, an error, close)."""
        with self._lock:
            self._stopped = reason
            self._asked[:] = 0.0

    def resume(self) -> None:
        with self._lock:
            self._stopped = None

    @property
    def stopped(self) -> str | None:
        return self._stopped

    # -- the servo's side --------------------------------------------------------------------

    def tick(self, now: float, velocity: np.ndarray, deadman: bool) -> np.ndarray:
        """The force to write this tick (a reused (3,) array), given the stylus velocity
        (m/s, device frame) and whether the deadman is held."""
        lim = self.limits
        dt = 0.0 if self._last_tick is None else max(0.0, now - self._last_tick)
        self._last_tick = now
        self.ticks += 1
        out = self._out
        with self._lock:
            stopped = self._stopped
            age = now - self._asked_t
            self._target[:] = self._asked
        reason = ("stopped: " + stopped if stopped is not None else
                  "deadman released" if not deadman else
                  "no request yet" if self._asked_t == -math.inf else
                  f"request {age * 1e3:.1f} ms old" if not age <= lim.timeout else "")
        if reason:
            out[:] = 0.0
            self.zero_reason = reason
            self.energy = max(self.energy, 0.0)  # nothing rendered: nothing owed
            return out
        tx, ty, tz = self._target
        norm = math.sqrt(tx * tx + ty * ty + tz * tz)
        if norm > lim.max_force:
            k = lim.max_force / norm
            tx, ty, tz = tx * k, ty * k, tz * k
        vx, vy, vz = float(velocity[0]), float(velocity[1]), float(velocity[2])
        if lim.damping > 0:
            tx, ty, tz = tx - lim.damping * vx, ty - lim.damping * vy, tz - lim.damping * vz
        if lim.passivity and dt > 0:
            # passivity controller: the damping along -v that leaves no energy generated
            vv = vx * vx + vy * vy + vz * vz
            trial = self.energy - (tx * vx + ty * vy + tz * vz) * dt
            if trial < 0 and vv > 1e-12:
                alpha = -trial / (dt * vv)
                tx, ty, tz = tx - alpha * vx, ty - alpha * vy, tz - alpha * vz
        norm = math.sqrt(tx * tx + ty * ty + tz * tz)
        if norm > lim.max_force:
            k = lim.max_force / norm
            tx, ty, tz = tx * k, ty * k, tz * k
        # no step: the rendered force moves toward all of that at max_rate (the first tick
        # of all stays at zero); what the rate holds back of the passivity controller's
        # damping stays in the energy account and is dissipated in the next ticks
        step = lim.max_rate * dt
        dx, dy, dz = tx - out[0], ty - out[1], tz - out[2]
        d = math.sqrt(dx * dx + dy * dy + dz * dz)
        if d > step:
            k = step / d if d > 0 else 0.0
            dx, dy, dz = dx * k, dy * k, dz * k
        fx, fy, fz = out[0] + dx, out[1] + dy, out[2] + dz
        if dt > 0:
            # passivity observer: the energy taken from the hand, with what was rendered
            self.energy -= (fx * vx + fy * vy + fz * vz) * dt
        out[0], out[1], out[2] = fx, fy, fz
        self.zero_reason = ""
        return out


class StylusVelocity:
    """The stylus tip's velocity from its sampled positions, as the Omni's drivers estimate
    it (device-facts §4: a second-order backward difference, then a first-order low-pass
    at ``cutoff`` Hz); m/s, a reused (3,) array. Plain floats: it runs at every servo tick."""

    def __init__(self, cutoff: float = 20.0) -> None:
        self.cutoff = cutoff
        self._p1 = (0.0, 0.0, 0.0)
        self._p2 = (0.0, 0.0, 0.0)
        self._t1 = math.nan
        self._t2 = math.nan
        self.v = np.zeros(3)
        self._tau = 1.0 / (2.0 * math.pi * cutoff)

    def update(self, t: float, x: float, y: float, z: float) -> np.ndarray:
        t1, t2 = self._t1, self._t2
        if t > t1 > t2:
            h = 0.5 * (t - t2)
            a = h / (h + self._tau)
            (x1, y1, z1), (x2, y2, z2) = self._p1, self._p2
            v = self.v
            k = 1.0 / (2.0 * h)
            v[0] += a * ((3.0 * x - 4.0 * x1 + x2) * k - v[0])
            v[1] += a * ((3.0 * y - 4.0 * y1 + y2) * k - v[1])
            v[2] += a * ((3.0 * z - 4.0 * z1 + z2) * k - v[2])
        self._p2, self._p1 = self._p1, (x, y, z)
        self._t2, self._t1 = t1, t
        return self.v
