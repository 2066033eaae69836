"""Real-time sessions on the real clock, with the shipped deadline settings (five missed
deadlines in a row halt): the simulated arm and the bus monitor in their own processes, and
a master read by a 1 kHz servo thread that takes the interpreter lock every millisecond,
as OpenHaptics' servo callback does. The targets (≤ 0.1 % missed deadlines, jitter) are
measured by ``python -m bench realtime`` (250 Hz too: on a machine several times slower
than this one a 4 ms cycle has no slack left, so it is a bench figure, not a test); these
tests check that a session holds its rate and that the 1 kHz callback costs it no
deadline."""

from __future__ import annotations

import ctypes
import math
import sys
import threading
import time
import types

from hardware.masters.omni_ranges import HOME as INKWELL
from modelctl.loop.session import SessionOptions, build_session
from modelctl.seams import DEADMAN

Vec3 = ctypes.c_double * 3
#: missed deadlines a test tolerates, as a fraction of the cycles: the target (0.1 %) is
#: measured by the bench on a known machine; a test machine may be shared and several times
#: slower, and a test must not fail for it (five misses in a row still halt, and fail it)
MISS_FRACTION = 0.02


def _checked(summary: dict) -> None:
    assert summary["halt"] is None, summary["halt"]
    assert summary["deadline_misses"] <= MISS_FRACTION * summary["cycles"], (
        summary["deadline_misses"], summary["cycles"], summary["cycle_us"])
    assert summary["unsafe_commands"] == 0


def test_a_realtime_session_holds_100_hz() -> None:
    with build_session(SessionOptions(realtime=True, duration=5.0, run_dir=None)) as s:
        assert s.arm_process is not None and s.arm_process.alive
        summary = s.run()
    _checked(summary)
    assert summary["cycles"] >= 490
    assert summary["commands_judged_by_monitor"] > 0


class FakeOpenHaptics:
    """The parts of pyOpenHaptics the Omni master uses, with a servo scheduler thread that
    calls the callback every millisecond (OpenHaptics' 1 kHz servo loop): a hand that holds
    the deadman and sways the waist ±0.15 rad at 0.5 Hz."""

    def __init__(self) -> None:
        self.ticks = 0
        self.t0 = time.monotonic()
        #: the servo thread samples nothing before this monotonic time (a stalled thread)
        self.paused_until = 0.0
        self.stop = threading.Event()

    def modules(self) -> dict[str, types.ModuleType]:
        pkg = types.ModuleType("pyOpenHaptics")
        hd = types.ModuleType("pyOpenHaptics.hd")
        hd_device = types.ModuleType("pyOpenHaptics.hd_device")
        hd_callback = types.ModuleType("pyOpenHaptics.hd_callback")
        hd.HD_BAD_HANDLE = 0xFFFFFFFF
        fake = self

        def get_joints():
            t = time.monotonic() - fake.t0
            return Vec3(INKWELL[0] + 0.15 * math.sin(math.pi * t), INKWELL[1], INKWELL[2])

        hd.get_joints = get_joints
        hd.get_gimbals = lambda: Vec3(INKWELL[3], INKWELL[4], INKWELL[5])
        hd.get_buttons = lambda: DEADMAN if time.monotonic() - fake.t0 > 0.5 else 0
        hd.set_force = lambda f: None

        def decorator(fn):
            def wrapped():
                fn()
                return 1
            wrapped.decorated = True
            return wrapped

        hd_callback.hd_callback = decorator

        class HapticDevice:
            def __init__(self, callback, device_name="Default Device", scheduler_type="async"):
                self.id = 0

                def scheduler() -> None:
                    next_t = time.monotonic()
                    while not fake.stop.is_set():
                        if time.monotonic() >= fake.paused_until:
                            callback()
                            fake.ticks += 1
                        next_t += 0.001
                        time.sleep(max(0.0, next_t - time.monotonic()))

                self.thread = threading.Thread(target=scheduler, daemon=True)
                self.thread.start()

            def close(self):
                fake.stop.set()
                self.thread.join(timeout=2.0)

        hd_device.HapticDevice = HapticDevice
        pkg.hd, pkg.hd_device, pkg.hd_callback = hd, hd_device, hd_callback
        return {"pyOpenHaptics": pkg, "pyOpenHaptics.hd": hd,
                "pyOpenHaptics.hd_device": hd_device, "pyOpenHaptics.hd_callback": hd_callback}


def test_a_1khz_servo_callback_does_not_cost_the_loop_its_deadlines(monkeypatch) -> None:
    fake = FakeOpenHaptics()
    for name, module in fake.modules().items():
        monkeypatch.setitem(sys.modules, name, module)
    with build_session(SessionOptions(master="omni", no_scene=True, duration=5.0,
                                      run_dir=None)) as s:
        s.loop.p.task = None          # free motion: no task that is finished at once
        ticks0, t0 = fake.ticks, time.monotonic()
        summary = s.run()
        rate = (fake.ticks - ticks0) / (time.monotonic() - t0)
    _checked(summary)
    assert rate > 900                 # the callback ran at about 1 kHz the whole session
    moved = summary["status_counts"].get("accepted", 0)
    assert moved > 0.8 * summary["cycles"]     # the arm followed the hand, cycle by cycle


def test_a_servo_thread_stalled_at_the_start_does_not_halt_the_first_cycle(
        monkeypatch) -> None:
    """The servo thread samples nothing from 40 ms before the start-up ends to 40 ms after
    (as when the start-up holds the interpreter: a full garbage collection of a large
    process; in CI a first reading 21 ms old halted a session at once): the
    loop waits, bounded (0.2 s), for a fresh reading instead of halting its first cycle on
    a stale one. A reading that stays stale still halts (tests/modelctl/loop/
    test_faults.py)."""
    from modelctl.loop import teleop

    fake = FakeOpenHaptics()
    for name, module in fake.modules().items():
        monkeypatch.setitem(sys.modules, name, module)
    freeze = teleop.gc.freeze

    def freeze_while_the_servo_stalls() -> None:
        freeze()
        fake.paused_until = time.monotonic() + 0.08   # 40 ms into the first cycles
        time.sleep(0.04)

    monkeypatch.setattr(teleop.gc, "freeze", freeze_while_the_servo_stalls)
    with build_session(SessionOptions(master="omni", no_scene=True, duration=1.0,
                                      run_dir=None)) as s:
        s.loop.p.task = None
        summary = s.run()
    assert summary["halt"] is None, summary["halt"]
    assert summary["cycles"] >= 95


def test_the_simulated_arm_process_dying_halts_the_session() -> None:
    with build_session(SessionOptions(realtime=True, duration=20.0, run_dir=None)) as s:
        def kill(loop):
            if loop.t > 1.0 and s.arm_process.alive:
                s.arm_process.process.kill()
        s.loop.p.watchers = (kill,)
        summary = s.run()
    assert summary["halt"]["cause"] == "driver"
    assert summary["duration_s"] < 1.5          # within a cycle or two of the death


def test_the_monitor_process_dying_halts_the_session() -> None:
    with build_session(SessionOptions(realtime=True, duration=20.0, run_dir=None)) as s:
        monitor = s.loop.p.monitor

        def kill(loop):
            if loop.t > 1.0 and monitor.proc.poll() is None:
                monitor.proc.kill()
        s.loop.p.watchers = (kill,)
        summary = s.run()
    assert summary["halt"]["cause"] == "monitor"
    assert "no longer watched" in summary["halt"]["message"]
    assert summary["duration_s"] < 1.5
