"""The SensAble Phantom Omni (Geomagic/3D Systems Touch) through OpenHaptics.

Uses the PyPI package ``pyOpenHaptics`` (``pip install modelctl[omni]``), a ctypes wrapper of
the vendor's ``libHD.so`` / ``HD.dll``; that library (the OpenHaptics runtime) and the Touch
device driver come from 3D Systems and must be installed separately. ``pyOpenHaptics`` loads
``libHD.so`` when it is imported and raises ``OSError`` without it, so it is imported only
when an :class:`OmniMaster` is opened, and a missing package or library becomes one
:class:`~hardware.masters.errors.MasterUnavailableError` line saying what to install.

How it runs (device-facts §4.1, §4.5): ``HapticDevice(callback=…, scheduler_type="async")``
initialises the device, starts the OpenHaptics scheduler and calls the servo callback in
the scheduler's own thread at about 1 kHz. The callback reads ``HD_CURRENT_JOINT_ANGLES``
(``hd.get_joints()``), ``HD_CURRENT_GIMBAL_ANGLES`` (``hd.get_gimbals()``) and
``HD_CURRENT_BUTTONS`` (``hd.get_buttons()``), stamps them with the loop's clock and copies
them into a preallocated buffer under a lock. :meth:`OmniMaster.read` copies the newest
reading out under the same lock: it never waits for the device (at most for the callback's
copy of nine numbers), and the loop judges staleness from ``MasterState.time``. An error in
the callback is kept and raised by the next ``read()`` as a :class:`MasterError`, so the
loop halts the arm. :meth:`OmniMaster.close` stops the scheduler and disables the device.

Conventions. ``read().joints`` is the raw convention of :class:`modelctl.seams.MasterState`
for the Omni: θ1 waist, θ2 shoulder, θ3 the ABSOLUTE lower-arm angle (thesis §3), θ4 … θ6
gimbal yaw, pitch, roll, rad. What the device reports at index 2 depends on the device and
driver (device-facts §4.2, "convention trap"): the Linux ROS drivers read it as the
absolute θ3, JHU's sawSensablePhantom reads a relative elbow (−36° at the inkwell, where
θ3 = −21°). Hence the explicit option ``elbow``: ``"absolute"`` (default) passes index 2
through; ``"relative"`` converts θ3 = reading[2] + reading[1]. Check it once at the inkwell:
θ ≈ (0, 0.26, −0.37 absolute | −0.63 relative, 0, 0.79, 0) rad. The gimbal angles are passed
through as ``gimbal_scale * reading + gimbal_offset`` (identity by default; older Omnis
need the driver-specific offsets of device-facts §4.3). The buttons are the
``HD_CURRENT_BUTTONS`` mask unchanged: bit 0 = button 1 (blue/dark grey, far) =
:data:`modelctl.seams.CUT`, bit 1 = button 2 (white/light grey, near) =
:data:`modelctl.seams.DEADMAN`. The device's millimetres are not used (joint angles only).

Force output (issue 19): with ``force=ForceLimits(...)`` the Omni renders what the loop asks
(:meth:`OmniMaster.render_force`, N, device frame) through :class:`~.force.ForceOutput`
in the servo callback: clamped, rate-limited, zero when the request is stale, the deadman
released, after :meth:`force_off` (a halt), on a device error and on close, and kept passive;
``hd.set_force`` (``HD_CURRENT_FORCE``) is written at every tick, zero when force output is
off, so the device never holds a stale force. OpenHaptics' ``HD_FORCE_RAMPING`` is enabled
at open where the wrapper reaches ``hdEnable``. The stylus velocity the passivity check
needs comes from the armature angles (eq. 3.1) by the drivers' filtered difference.

UNVERIFIED without hardware: this class is tested against a fake ``pyOpenHaptics`` module
with the same functions; the real library, the thread timing and the index-2 convention of
a particular Omni have not been checked here.

Depends only on ``modelctl.seams`` and the pure-numpy ``modelctl.kinematics.omni``.
"""

from __future__ import annotations

import importlib
import threading
from types import ModuleType
from typing import Any

import numpy as np

from modelctl.kinematics.omni import fk_scalar
from modelctl.seams import DEADMAN, Clock, MasterState

from .errors import MasterError, MasterInputError, MasterUnavailableError
from .force import ForceLimits, ForceOutput, StylusVelocity

INSTALL_HINT = ("install the OpenHaptics runtime (libHD.so) and the Touch/Omni device driver "
                "from 3D Systems, then `pip install modelctl[omni]` (pyOpenHaptics)")
ELBOW_CONVENTIONS = ("absolute", "relative")
#: OpenHaptics' invalid device handle (HD_BAD_HANDLE), if the wrapper does not export it
_BAD_HANDLE = 0xFFFFFFFF


def import_openhaptics() -> tuple[ModuleType, ModuleType, Any]:
    """``(pyOpenHaptics.hd, pyOpenHaptics.hd_device, hd_callback)``, or a one-line
    :class:`MasterUnavailableError` saying what is missing and what to install."""
    try:
        hd = importlib.import_module("pyOpenHaptics.hd")
        hd_device = importlib.import_module("pyOpenHaptics.hd_device")
        hd_callback = importlib.import_module("pyOpenHaptics.hd_callback").hd_callback
    except ImportError as exc:
        raise MasterUnavailableError(
            f"Phantom Omni: the Python package pyOpenHaptics is missing ({exc}); "
            f"{INSTALL_HINT}") from None
    except OSError as exc:
        raise MasterUnavailableError(
            f"Phantom Omni: pyOpenHaptics cannot load the OpenHaptics library "
            f"({' '.join(str(exc).split())}); {INSTALL_HINT}") from None
    return hd, hd_device, hd_callback


class OmniMaster:
    """The Phantom Omni as a :class:`modelctl.seams.Master` (see the module docstring).

    ``device_name``: the OpenHaptics device name ("Default Device", or a name set in Touch
    Setup). ``elbow``: what the device reports at joint index 2, ``"absolute"`` θ3 or
    ``"relative"`` θ3 − θ2. ``first_reading_timeout``: s of wall time to wait for the first
    servo callback before giving up.
    """

    n_joints = 6

    def __init__(self, clock: Clock, *, device_name: str = "Default Device",
                 elbow: str = "absolute", gimbal_scale: object = (1.0, 1.0, 1.0),
                 gimbal_offset: object = (0.0, 0.0, 0.0),
                 first_reading_timeout: float = 1.0,
                 force: ForceLimits | None = None) -> None:
        if elbow not in ELBOW_CONVENTIONS:
            raise MasterInputError(
                f"Phantom Omni: elbow={elbow!r} is not a convention; use 'absolute' (index 2 "
                "is θ3) or 'relative' (index 2 is θ3 − θ2)")
        scale = np.asarray(gimbal_scale, dtype=float)
        offset = np.asarray(gimbal_offset, dtype=float)
        if scale.shape != (3,) or offset.shape != (3,) or not (
                np.all(np.isfinite(scale)) and np.all(np.isfinite(offset))):
            raise MasterInputError(
                "Phantom Omni: gimbal_scale and gimbal_offset must be 3 finite numbers each")
        self.device_name = device_name
        self.elbow = elbow
        self._relative = elbow == "relative"
        self._scale = scale
        self._offset = offset
        self._clock = clock
        self._lock = threading.Lock()
        self._buf = np.zeros(6)              # written by the servo thread only
        self._buf_time = float("nan")
        self._buf_buttons = 0
        self._samples = 0
        self._fault: str | None = None
        self._first = threading.Event()
        self._state = MasterState(float("nan"), np.zeros(6), 0)
        self._arm = self._state.joints[:3]
        self._gimbal = self._state.joints[3:]
        self._device: Any = None
        #: the force the device may render (None: force output off, zero written each tick)
        self.force = ForceOutput(force) if force is not None else None
        self._velocity = StylusVelocity()
        self._theta = np.zeros(3)
        self._zero = [0.0, 0.0, 0.0]
        self._closing = False

        self._hd, hd_device, hd_callback = import_openhaptics()

        @hd_callback
        def servo() -> None:
            self._servo_step()

        self._callback = servo               # keep it alive: ctypes does not hold it
        try:
            self._device = hd_device.HapticDevice(callback=servo, device_name=device_name,
                                                  scheduler_type="async")
        except Exception as exc:
            raise MasterUnavailableError(
                f"Phantom Omni {device_name!r}: OpenHaptics could not open the device "
                f"({type(exc).__name__}: {' '.join(str(exc).split())}); check the cable and "
                "power, and that Touch Setup / Touch Diagnostic sees it") from None
        handle = getattr(self._device, "id", None)
        if handle is None or handle == getattr(self._hd, "HD_BAD_HANDLE", _BAD_HANDLE):
            self.close()
            raise MasterUnavailableError(
                f"Phantom Omni {device_name!r}: OpenHaptics gave no device handle; check the "
                "cable and power, the device name, and that Touch Diagnostic sees it")
        if not self._first.wait(first_reading_timeout):
            self.close()
            raise MasterUnavailableError(
                f"Phantom Omni {device_name!r}: no servo callback within "
                f"{first_reading_timeout:g} s after opening; the OpenHaptics scheduler did not "
                "start (check the device in Touch Diagnostic)")
        if self._fault is not None:
            self.close()
            self._raise_fault()
        if self.force is not None:
            _enable_ramping(self._hd)

    # -- the servo thread -----------------------------------------------------------------
    def _servo_step(self) -> None:
        """One servo tick (OpenHaptics' thread, ≈ 1 kHz): copy the device state."""
        try:
            q = self._hd.get_joints()
            g = self._hd.get_gimbals()
            b = int(self._hd.get_buttons())
            t = self._clock.now()
        except Exception as exc:            # keep the cause; read() raises it in the loop
            if self._fault is None:
                self._fault = f"{type(exc).__name__}: {' '.join(str(exc).split())}"
            if self.force is not None:
                self.force.stop(f"device error: {self._fault}")
            self._write_force(None)
            self._first.set()
            return
        self._render(q, b, t)
        buf = self._buf
        with self._lock:
            buf[0], buf[1], buf[2] = q[0], q[1], q[2]
            buf[3], buf[4], buf[5] = g[0], g[1], g[2]
            self._buf_buttons = b
            self._buf_time = t
            self._samples += 1
        if not self._first.is_set():
            self._first.set()

    def _render(self, q: Any, buttons: int, t: float) -> None:
        """This tick's force: zero without force output or while closing, else what
        :class:`ForceOutput` allows, from the stylus velocity (eq. 3.1 on the armature)."""
        fo = self.force
        if fo is None or self._closing:
            self._write_force(None)
            return
        t3 = q[2] + q[1] if self._relative else q[2]
        v = self._velocity.update(t, *fk_scalar(q[0], q[1], t3))
        self._write_force(fo.tick(t, v, bool(buttons & DEADMAN)))

    def _write_force(self, force: np.ndarray | None) -> None:
        try:
            self._hd.set_force(self._zero if force is None else
                               [float(force[0]), float(force[1]), float(force[2])])
        except Exception as exc:            # a device that cannot take a force: stop it
            if self.force is not None:
                self.force.stop(f"set_force failed: {type(exc).__name__}: {exc}")
            if self._fault is None:
                self._fault = f"set_force failed: {type(exc).__name__}: {exc}"

    # -- the force channel (issue 19) ----------------------------------------------------
    def render_force(self, force: np.ndarray, t: float) -> None:
        """Ask for ``force`` (N, device frame) at loop time ``t``; the servo decides."""
        if self.force is not None:
            self.force.request(force, t)

    def force_off(self, reason: str) -> None:
        """Zero from the next servo tick on, latched (a halt, the end of the session)."""
        if self.force is not None:
            self.force.stop(reason)

    def _raise_fault(self) -> None:
        if self._fault is not None:
            raise MasterError(
                f"Phantom Omni {self.device_name!r}: reading the device failed in the servo "
                f"callback ({self._fault}); check the device, then restart")

    # -- the Master seam ------------------------------------------------------------------
    @property
    def samples(self) -> int:
        """How many servo callbacks have copied a reading so far."""
        return self._samples

    def read(self) -> MasterState:
        """The newest reading (raw convention, θ3 absolute), stamped when the servo thread
        took it. The same :class:`MasterState` is returned and overwritten by every call."""
        self._raise_fault()
        s = self._state
        with self._lock:
            s.joints[:] = self._buf
            s.time = self._buf_time
            s.buttons = self._buf_buttons
        if self._relative:
            self._arm[2] += self._arm[1]
        np.multiply(self._gimbal, self._scale, out=self._gimbal)
        np.add(self._gimbal, self._offset, out=self._gimbal)
        return s

    def close(self) -> None:
        """Zero the force, stop the scheduler and disable the device (safe to call twice)."""
        self._closing = True
        if self.force is not None:
            self.force.stop("closed")
        device, self._device = self._device, None
        if device is not None:
            device.close()
            self._write_force(None)


def _enable_ramping(hd: ModuleType) -> None:
    """OpenHaptics' ``HD_FORCE_RAMPING`` (a ramp at force enable), where the wrapper gives
    access to ``hdEnable``; the device layer's own rate limit holds either way."""
    lib = getattr(hd, "_lib_hd", None)
    code = getattr(hd, "HD_FORCE_RAMPING", None)
    enable = getattr(lib, "hdEnable", None)
    if enable is not None and code is not None:
        enable(code)
