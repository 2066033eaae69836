"""The Omni master against a fake ``pyOpenHaptics`` (the real one needs libHD.so and a device;
the fake, with the wrapper's functions and threading, is ``fake_openhaptics.py``)."""

from __future__ import annotations

import sys
import time

import numpy as np
import pytest

from hardware.masters import MasterError, MasterInputError, MasterUnavailableError, OmniMaster
from hardware.masters.force import ForceLimits
from hardware.masters.omni import import_openhaptics
from modelctl.seams import CUT, DEADMAN, DeviceError, Master
from tests.hardware.masters.fake_openhaptics import FakeDevice, make_fake


class TickClock:
    """A clock that reads the device's tick: a reading's time tells which tick it is from."""

    def __init__(self, dev: FakeDevice) -> None:
        self.dev = dev

    def now(self) -> float:
        return self.dev.tick * 1e-3

    def sleep(self, seconds: float) -> None: ...

    def sleep_until(self, t: float) -> None: ...


@pytest.fixture
def dev(monkeypatch):
    d = FakeDevice()
    for name, module in make_fake(d).items():
        monkeypatch.setitem(sys.modules, name, module)
    yield d
    if getattr(d, "stop", None) is not None:
        d.stop.set()
        d.thread.join(timeout=2.0)


def wait_for(pred, timeout=2.0):
    end = time.monotonic() + timeout
    while not pred():
        assert time.monotonic() < end, "timed out"
        time.sleep(0.001)


def test_reads_joints_gimbals_buttons(dev):
    dev.joints, dev.gimbals, dev.buttons = [0.1, 0.2, -0.3], [0.4, 0.5, 0.6], DEADMAN
    m = OmniMaster(TickClock(dev), device_name="Left Omni")
    try:
        assert isinstance(m, Master) and m.n_joints == 6
        assert dev.calls[0] == "open Left Omni async"
        s = m.read()
        np.testing.assert_array_equal(s.joints, [0.1, 0.2, -0.3, 0.4, 0.5, 0.6])
        assert s.deadman and not s.cut
        dev.buttons = DEADMAN | CUT
        wait_for(lambda: m.read().buttons == DEADMAN | CUT)
    finally:
        m.close()


def test_read_returns_the_newest_reading_with_its_servo_timestamp(dev):
    m = OmniMaster(TickClock(dev))
    try:
        n = m.samples
        wait_for(lambda: m.samples > n + 20)
        s = m.read()
        assert s.time <= dev.tick * 1e-3 and s.time >= (dev.tick - 50) * 1e-3
    finally:
        m.close()


def test_readings_are_copied_whole_under_the_lock(dev):
    """Every reading comes from one servo tick: six angles, buttons and time agree. The
    threads switch every few microseconds here, so that a torn copy would show."""
    dev.pattern = True
    interval = sys.getswitchinterval()
    sys.setswitchinterval(1e-5)
    m = OmniMaster(TickClock(dev))
    try:
        seen = set()
        end = time.monotonic() + 0.3
        while time.monotonic() < end:
            s = m.read()
            k = s.joints[0]
            assert np.all(s.joints == k), s.joints
            assert s.time == k * 1e-3 and s.buttons == int(k) & 3
            seen.add(k)
        assert len(seen) > 10                         # it did read many different ticks
    finally:
        sys.setswitchinterval(interval)
        m.close()


def test_relative_elbow_and_gimbal_mapping(dev):
    dev.joints, dev.gimbals = [0.0, 0.2618, -0.6283], [0.1, 0.2, 0.3]   # inkwell, relative
    m = OmniMaster(TickClock(dev), elbow="relative", gimbal_scale=(1, -1, 1),
                   gimbal_offset=(0.5, 0.0, -0.5))
    try:
        np.testing.assert_allclose(m.read().joints,
                                   [0.0, 0.2618, -0.3665, 0.6, -0.2, -0.2], atol=1e-12)
        np.testing.assert_allclose(m.read().joints[2], -0.3665, atol=1e-12)   # not twice
    finally:
        m.close()
    a = OmniMaster(TickClock(dev), elbow="absolute")
    try:
        assert a.read().joints[2] == -0.6283
    finally:
        a.close()


def test_close_stops_the_scheduler_and_closes_the_device(dev):
    dev.handle = 7
    m = OmniMaster(TickClock(dev))
    m.close()
    assert dev.calls[-2:] == ["stop_scheduler", "close_device 7"]
    assert not dev.thread.is_alive()
    n = m.samples
    time.sleep(0.01)
    assert m.samples == n                           # no callback after close
    m.close()                                       # twice is harmless
    assert dev.calls.count("stop_scheduler") == 1


def test_a_fault_in_the_servo_callback_is_raised_by_read(dev):
    dev.fail_after = 30
    m = OmniMaster(TickClock(dev))
    try:
        wait_for(lambda: dev.tick > 40)
        with pytest.raises(MasterError, match=r"servo callback \(RuntimeError: HD_COMM_ERROR "
                                              r"device unplugged\)") as info:
            m.read()
        assert "\n" not in str(info.value)
    finally:
        m.close()


def test_a_fault_in_the_first_callback_is_raised_at_open_and_closes(dev):
    dev.fail_after = 0
    with pytest.raises(MasterError, match="HD_COMM_ERROR"):
        OmniMaster(TickClock(dev))
    assert dev.calls[-2:] == ["stop_scheduler", "close_device 0"]


def test_no_first_reading_is_an_error_and_closes(dev):
    dev.schedule = False
    with pytest.raises(MasterUnavailableError, match=r"no servo callback within 0\.05 s"):
        OmniMaster(TickClock(dev), first_reading_timeout=0.05)
    assert dev.calls[-1] == "close_device 0"
    assert not dev.thread.is_alive()


@pytest.mark.parametrize("handle", [None, 0xFFFFFFFF])
def test_a_bad_handle_is_an_error(dev, handle):
    dev.handle = handle
    with pytest.raises(MasterUnavailableError, match="gave no device handle"):
        OmniMaster(TickClock(dev))
    assert "stop_scheduler" in dev.calls


def test_open_failure_is_one_line(dev):
    dev.raise_on_open = SystemError("HD_DEVICE_FAULT\n(0x0101)")
    with pytest.raises(MasterUnavailableError,
                       match=r"could not open the device \(SystemError: HD_DEVICE_FAULT "
                             r"\(0x0101\)\); check the cable") as info:
        OmniMaster(TickClock(dev))
    assert "\n" not in str(info.value)


def test_bad_options(dev):
    with pytest.raises(MasterInputError, match="elbow='rel'"):
        OmniMaster(TickClock(dev), elbow="rel")
    with pytest.raises(MasterInputError, match="3 finite numbers"):
        OmniMaster(TickClock(dev), gimbal_offset=(0.0, np.nan, 0.0))
    assert dev.calls == []                          # the device was not opened


def test_missing_package_says_what_to_install(monkeypatch):
    monkeypatch.setitem(sys.modules, "pyOpenHaptics", None)     # import raises ImportError
    with pytest.raises(MasterUnavailableError) as info:
        import_openhaptics()
    msg = str(info.value)
    assert "pyOpenHaptics is missing" in msg and "pip install modelctl[omni]" in msg
    assert "OpenHaptics runtime (libHD.so)" in msg and "\n" not in msg
    assert isinstance(info.value, DeviceError)


def test_missing_libhd_says_what_to_install(monkeypatch, tmp_path):
    """A real import of a package that, like pyOpenHaptics, loads libHD.so at import."""
    pkg = tmp_path / "pyOpenHaptics"
    pkg.mkdir()
    (pkg / "__init__.py").write_text("")
    (pkg / "hd.py").write_text(
        "raise OSError('libHD.so: cannot open shared object file:\\n No such file')\n")
    for name in [n for n in sys.modules if n.startswith("pyOpenHaptics")]:
        monkeypatch.delitem(sys.modules, name)
    monkeypatch.syspath_prepend(str(tmp_path))
    with pytest.raises(MasterUnavailableError,
                       match=r"cannot load the OpenHaptics library \(libHD.so: cannot open "
                             r"shared object file: No such file\); install the OpenHaptics "
                             r"runtime") as info:
        OmniMaster(TickClock(FakeDevice()))
    assert "\n" not in str(info.value)
    for name in [n for n in sys.modules if n.startswith("pyOpenHaptics")]:
        monkeypatch.delitem(sys.modules, name)



# -- force output (issue 19): every HD_CURRENT_FORCE the fake device was given -----------------

def _forces_after(dev, n: int) -> list[tuple[float, float, float]]:
    start = len(dev.forces)
    wait_for(lambda: len(dev.forces) >= start + n)
    return dev.forces[start:]


def test_without_force_output_every_tick_writes_zero(dev):
    m = OmniMaster(TickClock(dev))
    try:
        m.render_force(np.array([1.0, 0.0, 0.0]), 0.0)   # ignored: no force output
        assert all(f == (0.0, 0.0, 0.0) for f in _forces_after(dev, 50))
        assert not any(c.startswith("hdEnable") for c in dev.calls)
    finally:
        m.close()


def test_the_force_is_ramped_clamped_and_zeroed_on_release_stop_and_close(dev):
    dev.buttons = DEADMAN
    m = OmniMaster(TickClock(dev), force=ForceLimits(max_force=1.0, max_rate=40.0,
                                                      timeout=0.5))
    try:
        assert f"hdEnable {0x4010:#x}" in dev.calls          # HD_FORCE_RAMPING at enable
        clock = TickClock(dev)

        def ask(f):
            m.render_force(np.array(f), clock.now())

        ask([3.0, 0.0, 0.0])                      # asked 3 N: clamped to 1 N, no step
        wait_for(lambda: dev.forces[-1][0] > 0.999)
        written = np.array(dev.forces)
        assert np.linalg.norm(written, axis=1).max() <= 1.0 + 1e-12
        steps = np.linalg.norm(np.diff(written, axis=0), axis=1)
        assert steps.max() <= 40.0 * 0.001 * 1.0001   # ≤ max_rate per 1 ms servo tick
        dev.buttons = 0                           # the deadman is let go
        wait_for(lambda: dev.forces[-1] == (0.0, 0.0, 0.0))
        dev.buttons = DEADMAN
        ask([0.0, 0.5, 0.0])
        wait_for(lambda: dev.forces[-1][1] > 0.49)
        m.force_off("halt")                       # a halt: zero, and it stays zero
        wait_for(lambda: dev.forces[-1] == (0.0, 0.0, 0.0))
        ask([0.0, 0.5, 0.0])
        assert all(f == (0.0, 0.0, 0.0) for f in _forces_after(dev, 30))
    finally:
        m.close()
    assert dev.forces[-1] == (0.0, 0.0, 0.0)      # the last force written is zero


def test_a_stale_request_and_a_device_error_zero_the_force(dev):
    dev.buttons = DEADMAN
    m = OmniMaster(TickClock(dev), force=ForceLimits(timeout=0.02))
    clock = TickClock(dev)
    try:
        m.render_force(np.array([0.0, 0.0, 0.8]), clock.now())
        wait_for(lambda: dev.forces[-1][2] > 0)
        # no new request: 20 ms of servo time later the force is zero
        wait_for(lambda: dev.forces[-1] == (0.0, 0.0, 0.0))
        assert "old" in m.force.zero_reason
        m.render_force(np.array([0.0, 0.0, 0.8]), clock.now())
        wait_for(lambda: dev.forces[-1][2] > 0)
        dev.fail_after = dev.tick                 # the device fails: zero at once
        wait_for(lambda: dev.forces[-1] == (0.0, 0.0, 0.0))
        assert m.force.stopped is not None and "device error" in m.force.stopped
    finally:
        m.close()
