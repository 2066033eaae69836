"""The force path's cost (issue 19), where it is paid:

1. *in the loop*: a scripted-operator session with ``--feedback`` in simulated time (30 s
   of simulated time), each cycle's ``_feedback`` timed (the feedback law after the command
   went out, the hand-over to the master, the rendered force read back): all engaged
   cycles, the cycles far from every boundary (one comparison of the guard's margins), and
   those near one or refused (the stylus map, the rule's linearisation, the proxy). The
   law runs after the frames are on the bus, so it is off the critical path; it is inside
   the whole cycle, and its p99 is what a deadline pays.
2. *in the 1 kHz callback*: the Omni's servo step (read the six angles and the buttons,
   stamp, render, copy into the locked buffer) with force output off (a zero written) and
   on (the stylus tip by eq. 3.1, its velocity, the clamp, the ramp and the passivity
   controller), against a minimal in-process stand-in for pyOpenHaptics that returns fixed
   readings: the figure is modelctl's own per-tick work, not OpenHaptics'.
3. *in the simulated operator's Omni*: a reading with motors, without and with the
   compliant hand that the rendered force displaces (:mod:`modelctl.operator.hand`).

Every figure is printed beside its ratio to a Pinocchio FK + frame Jacobian call timed in
the same run. Run: ``python -m bench feedback``.
"""

from __future__ import annotations

import ctypes
import sys
import time
import types

import numpy as np

from bench.reference import ratio, reference_us
from hardware.masters.force import ForceLimits
from modelctl.clock import RealClock
from modelctl.loop.session import SessionOptions, build_session
from modelctl.seams import DEADMAN

SECONDS = 30.0
TICKS = 20000


def _stats(us: np.ndarray) -> str:
    if not len(us):
        return "no cycles"
    return (f"median {np.median(us):6.1f} µs  p99 {np.percentile(us, 99):6.1f} µs  "
            f"max {us.max():7.1f} µs  [{len(us)}]")


def _in_loop(ref: float) -> None:
    with build_session(SessionOptions(feedback=True, duration=SECONDS, run_dir=None)) as s:
        loop = s.loop
        law = loop.p.feedback
        inner = loop._feedback
        rows: list[tuple[float, bool]] = []

        def timed(ms, slave, strat, verdict, t, dt) -> None:
            t0 = time.perf_counter_ns()
            inner(ms, slave, strat, verdict, t, dt)
            us = (time.perf_counter_ns() - t0) / 1e3
            if loop.engaged and verdict is not None:
                far = (verdict.status.value == "accepted"
                       and not law.fixtures.any_near(verdict.margins))
                rows.append((us, far))

        loop._feedback = timed
        summary = s.run()
    us = np.array([r[0] for r in rows])
    far = np.array([r[1] for r in rows], dtype=bool)
    print(f"session: {summary['cycles']} cycles, feedback {summary['feedback']}")
    for label, sel in (("all engaged", slice(None)), ("far", far), ("near or refused", ~far)):
        x = us[sel]
        med = float(np.median(x)) if len(x) else float("nan")
        print(f"in the loop, {label:<16} {_stats(x)}  (median {ratio(med, ref)})")
    print(f"in the loop, mean over engaged cycles {us.mean():.1f} µs per 10 ms cycle "
          f"({ratio(float(us.mean()), ref)})")


class _StandIn:
    """The few pyOpenHaptics calls the Omni makes, returning fixed readings; the scheduler
    calls the callback once at open (the Omni waits for a first reading), then the bench
    calls the servo step itself."""

    def __init__(self) -> None:
        vec = ctypes.c_double * 3
        self.joints = vec(0.05, 0.3, 0.2)
        self.gimbals = vec(0.0, 0.5, 0.0)
        self.written = 0

    def modules(self) -> dict[str, types.ModuleType]:
        pkg, hd, dev_mod, cb_mod = (types.ModuleType(n) for n in (
            "pyOpenHaptics", "pyOpenHaptics.hd", "pyOpenHaptics.hd_device",
            "pyOpenHaptics.hd_callback"))
        hd.HD_BAD_HANDLE, hd.HD_FORCE_RAMPING = 0xFFFFFFFF, 0x4010
        hd._lib_hd = types.SimpleNamespace(hdEnable=lambda code: None)
        hd.get_joints = lambda: self.joints
        hd.get_gimbals = lambda: self.gimbals
        hd.get_buttons = lambda: DEADMAN

        def set_force(f) -> None:
            self.written += 1

        hd.set_force = set_force
        hd.stop_scheduler = lambda: None
        hd.close_device = lambda handle: None
        cb_mod.hd_callback = lambda fn: fn

        class HapticDevice:
            def __init__(self, callback, device_name="Default Device", scheduler_type="async"):
                self.id = 0
                callback()

            def close(self) -> None:
                pass

        dev_mod.HapticDevice = HapticDevice
        pkg.hd, pkg.hd_device, pkg.hd_callback = hd, dev_mod, cb_mod
        return {m.__name__: m for m in (pkg, hd, dev_mod, cb_mod)}


def _servo_step_us(force: bool) -> np.ndarray:
    from hardware.masters.omni import OmniMaster

    stand_in = _StandIn()
    saved = {n: sys.modules.get(n) for n in stand_in.modules()}
    sys.modules.update(stand_in.modules())
    try:
        clock = RealClock()
        m = OmniMaster(clock, force=ForceLimits() if force else None)
        try:
            push = np.array([0.3, -0.2, 0.5])
            step = m._servo_step
            out = np.empty(TICKS)
            for k in range(TICKS):
                if force and k % 10 == 0:            # the loop's 100 Hz request
                    m.render_force(push, clock.now())
                stand_in.joints[0] = 0.05 + 1e-4 * (k % 200)   # the stylus moves
                t0 = time.perf_counter_ns()
                step()
                out[k] = (time.perf_counter_ns() - t0) / 1e3
            if force:
                assert m.force is not None and m.force.zero_reason == "", m.force.zero_reason
        finally:
            m.close()
    finally:
        for n, mod in saved.items():
            if mod is None:
                sys.modules.pop(n, None)
            else:
                sys.modules[n] = mod
    return out[100:]


def _callback(ref: float) -> None:
    for force in (False, True):
        us = _servo_step_us(force)
        med = float(np.median(us))
        label = "force on " if force else "force off"
        print(f"1 kHz servo step, {label}  {_stats(us)}  (median {ratio(med, ref)})")


def _sim_hand(ref: float) -> None:
    """The simulated Omni's reading with motors, without and with the compliant hand (the
    simulated operator's side: its tick, the hand's exact step and the Jacobian's damped
    inverse), a force of 1 N requested every tenth reading, 1 ms apart."""
    from hardware.masters.sim_omni import SimOmni
    from modelctl.clock import SimClock
    from modelctl.operator.hand import CompliantHand

    for hand in (False, True):
        clock = SimClock()
        m = SimOmni(clock)
        m.enable_force(ForceLimits())
        if hand:
            m.hold(CompliantHand())
        m.press(DEADMAN)
        push = np.array([0.0, 1.0, 0.0])
        out = np.empty(TICKS)
        for k in range(TICKS):
            if k % 10 == 0:
                m.render_force(push, clock.now())
            clock.sleep(0.001)
            t0 = time.perf_counter_ns()
            m.read()
            out[k] = (time.perf_counter_ns() - t0) / 1e3
        us = out[100:]
        label = "with the hand" if hand else "motors only  "
        print(f"simulated Omni read, {label} {_stats(us)}  "
              f"(median {ratio(float(np.median(us)), ref)})")


def main() -> None:
    ref = reference_us()
    print(f"reference (Pinocchio FK + frame Jacobian): {ref:.2f} µs")
    _in_loop(ref)
    _callback(ref)
    _sim_hand(ref)
    print(f"reference again: {reference_us():.2f} µs")


if __name__ == "__main__":
    main()
