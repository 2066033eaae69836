"""A fake ``pyOpenHaptics`` for the Omni tests (the real one needs libHD.so and a device).

It has the functions and the threading of the real wrapper (device-facts §4.5):
``hd_device.HapticDevice(callback=…, device_name=…, scheduler_type=…)`` starts a scheduler
thread that calls the callback (made by ``hd_callback.hd_callback``) every ``period`` s
until ``close()`` stops the scheduler and disables the device; ``hd.get_joints()`` and
``hd.get_gimbals()`` return ctypes ``c_double * 3`` arrays, ``hd.get_buttons()`` an int;
``hd.set_force`` (``HD_CURRENT_FORCE``) is recorded, every write, with the tick it was
written in and its time. (With ``pattern`` the gimbals come as a sequence that yields the
GIL on every read, for the tearing test; with ``stream`` the device replays a recorded
hand: ``stream(t)`` gives the six angles and the buttons at ``t`` s since the device
opened.)
"""

from __future__ import annotations

import ctypes
import threading
import time
import types
from collections.abc import Callable

Vec3 = ctypes.c_double * 3


class YieldingVec:
    """Three angles whose every element read gives the other threads a turn (time.sleep(0)),
    so that a copy of a reading that is not under the lock would be torn."""

    def __init__(self, values: list[float]) -> None:
        self.values = list(values)

    def __getitem__(self, i: int) -> float:
        time.sleep(0)
        return self.values[i]


class FakeDevice:
    """The device's state, advanced by the scheduler thread once per servo tick."""

    def __init__(self) -> None:
        self.tick = 0
        self.joints = [0.0, 0.0, 0.0]
        self.gimbals = [0.0, 0.0, 0.0]
        self.buttons = 0
        self.pattern = False          # every tick k: all six angles = k, buttons = k & 3
        self.fail_after: int | None = None
        self.calls: list[str] = []
        self.schedule = True          # False: the scheduler never calls back
        self.handle: int | None = 0
        self.raise_on_open: Exception | None = None
        self.forces: list[tuple[float, float, float]] = []   # every HD_CURRENT_FORCE written
        self.force_ticks: list[int] = []                     # … the tick it was written in
        self.force_times: list[float] = []                   # … and that tick's reading time
        self.read_time = 0.0                                 # time.monotonic() of get_joints
        self.period = 0.0002                                 # s between scheduler ticks
        #: a recorded hand: t (s since open) -> (six angles, buttons); None: the fields
        self.stream: Callable[[float], tuple[list[float], int]] | None = None
        self.opened_at = 0.0

    def advance(self) -> None:
        self.tick += 1
        if self.stream is not None:
            angles, self.buttons = self.stream(time.monotonic() - self.opened_at)
            self.joints, self.gimbals = list(angles[:3]), list(angles[3:6])
        if self.pattern:
            k = float(self.tick)
            self.joints = [k, k, k]
            self.gimbals = [k, k, k]
            self.buttons = self.tick & 3


def make_fake(dev: FakeDevice) -> dict[str, types.ModuleType]:
    pkg = types.ModuleType("pyOpenHaptics")
    hd = types.ModuleType("pyOpenHaptics.hd")
    hd_device = types.ModuleType("pyOpenHaptics.hd_device")
    hd_callback = types.ModuleType("pyOpenHaptics.hd_callback")
    hd.HD_BAD_HANDLE = 0xFFFFFFFF
    hd.HD_FORCE_RAMPING = 0x4010
    hd._lib_hd = types.SimpleNamespace(
        hdEnable=lambda code: dev.calls.append(f"hdEnable {code:#x}"))

    def check() -> None:
        if dev.fail_after is not None and dev.tick > dev.fail_after:
            raise RuntimeError("HD_COMM_ERROR\n  device unplugged")

    def get_joints():
        dev.read_time = time.monotonic()
        check()
        return Vec3(*dev.joints)

    def get_gimbals():
        return YieldingVec(dev.gimbals) if dev.pattern else Vec3(*dev.gimbals)

    def get_buttons():
        return dev.buttons

    def set_force(f):
        assert len(f) == 3 and all(isinstance(x, float) for x in f)
        dev.forces.append(tuple(f))
        dev.force_ticks.append(dev.tick)
        dev.force_times.append(dev.read_time)

    def stop_scheduler():
        dev.calls.append("stop_scheduler")
        dev.stop.set()
        dev.thread.join(timeout=2.0)

    def close_device(handle):
        dev.calls.append(f"close_device {handle}")

    hd.get_joints, hd.get_gimbals, hd.get_buttons = get_joints, get_gimbals, get_buttons
    hd.set_force = set_force
    hd.stop_scheduler, hd.close_device = stop_scheduler, close_device

    def decorator(fn):
        def wrapped():
            fn()
            return 1                                         # HD_CALLBACK_CONTINUE
        wrapped.decorated = True
        return wrapped

    hd_callback.hd_callback = decorator

    class HapticDevice:
        def __init__(self, callback, device_name="Default Device", scheduler_type="async"):
            dev.calls.append(f"open {device_name} {scheduler_type}")
            assert getattr(callback, "decorated", False), "the callback must be hd_callback'd"
            if dev.raise_on_open is not None:
                raise dev.raise_on_open
            self.id = dev.handle
            dev.stop = threading.Event()
            dev.opened_at = time.monotonic()

            def scheduler():
                while not dev.stop.is_set():
                    dev.advance()
                    if dev.schedule:
                        callback()
                    time.sleep(dev.period)

            dev.thread = threading.Thread(target=scheduler, daemon=True)
            dev.thread.start()

        def close(self):
            hd.stop_scheduler()
            hd.close_device(self.id)

    hd_device.HapticDevice = HapticDevice
    pkg.hd, pkg.hd_device, pkg.hd_callback = hd, hd_device, hd_callback
    return {"pyOpenHaptics": pkg, "pyOpenHaptics.hd": hd,
            "pyOpenHaptics.hd_device": hd_device, "pyOpenHaptics.hd_callback": hd_callback}
