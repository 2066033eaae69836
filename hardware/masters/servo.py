"""A master device sampled by its own 1 kHz servo thread, as OpenHaptics samples the Omni.

On the real clock the Phantom Omni is read by OpenHaptics' servo loop, a thread that
calls back into Python 1000 times a second and takes the interpreter lock each time
(:mod:`.omni`). :class:`ServoThreadMaster` gives every other master the same shape in a
real-time session: a daemon thread calls the device's ``read()`` at ``rate_hz`` on an
absolute schedule and copies the reading into a buffer under a lock; the control loop's
``read()`` copies the newest reading out (it never waits for the device, only for the
short copy). What the loop tells the device (``observe``, the scripted operator's eyes)
takes the device's own lock, so the device is never used by two threads at once.

The reading keeps the time the device took it, so the loop's stale-input check sees a
servo thread that fell behind.
"""

from __future__ import annotations

import contextlib
import threading
import time
from typing import Any

import numpy as np

from hardware.priority import raise_priority
from modelctl.seams import MasterState


class ServoThreadMaster:
    """``device`` read at ``rate_hz`` by a servo thread (see the module docstring)."""

    def __init__(self, device: Any, rate_hz: float = 1000.0,
                 scheduling: str | None = None) -> None:
        if not rate_hz > 0:
            raise ValueError(f"servo rate {rate_hz!r} Hz must be positive")
        self.device = device
        self.period = 1.0 / rate_hz
        self.n_joints = int(device.n_joints)
        #: the policy the servo thread asks for (hardware.priority; None: none)
        self.policy = scheduling
        self.scheduling = "normal"
        self._lock = threading.Lock()          # the buffer: held for a copy only
        self._device_lock = threading.Lock()   # the device: read by the servo, told by observe
        self._buffer = MasterState(-float("inf"), np.zeros(self.n_joints), 0)
        self._out = MasterState(-float("inf"), np.zeros(self.n_joints), 0)
        self._stop = threading.Event()
        self._error: BaseException | None = None
        #: servo ticks run, and ticks that started more than a period late
        self.ticks = 0
        self.late_ticks = 0
        self._sample()  # the first reading exists before the loop's first read
        self._thread = threading.Thread(target=self._run, name="master-servo", daemon=True)
        self._thread.start()

    def _sample(self) -> None:
        with self._device_lock:
            ms = self.device.read()
            self._copy_in(ms)

    def _copy_in(self, ms: MasterState) -> None:
        with self._lock:
            b = self._buffer
            b.time = ms.time
            b.joints[:] = ms.joints
            b.buttons = ms.buttons

    def _run(self) -> None:
        if self.policy is not None:  # as OpenHaptics' servo thread, beside the loop's
            self.scheduling = raise_priority("loop", self.policy)
        period = self.period
        next_t = time.monotonic()
        try:
            while not self._stop.is_set():
                next_t += period
                self._sample()
                self.ticks += 1
                delay = next_t - time.monotonic()
                if delay > 0:
                    time.sleep(delay)
                elif delay < -period:
                    self.late_ticks += 1
                    next_t = time.monotonic()  # fell behind: do not burst to catch up
        except BaseException as exc:  # reported by read(): the loop halts on it
            self._error = exc

    def read(self) -> MasterState:
        """The newest reading (a reused object; its ``time`` is when the device took it)."""
        if self._error is not None:
            raise self._error
        out = self._out
        with self._lock:
            b = self._buffer
            out.time = b.time
            out.joints[:] = b.joints
            out.buttons = b.buttons
        return out

    def observe(self, t: float, tip: np.ndarray) -> None:
        """Forward what the loop saw to the device (the scripted operator), under the lock."""
        observe = getattr(self.device, "observe", None)
        if observe is not None:
            with self._device_lock:
                observe(t, tip)

    # -- the force channel, forwarded to the device (its device layer decides) -----------
    def render_force(self, force: np.ndarray, t: float) -> None:
        self.device.render_force(force, t)

    def force_off(self, reason: str) -> None:
        self.device.force_off(reason)

    def rendered_force(self) -> np.ndarray:
        return self.device.rendered_force()

    @property
    def done(self) -> bool:
        return bool(getattr(self.device, "done", False))

    @property
    def ended(self) -> bool:
        return bool(getattr(self.device, "ended", False))

    def close(self) -> None:
        self._stop.set()
        self._thread.join(timeout=1.0)
        with contextlib.suppress(Exception):
            close = getattr(self.device, "close", None)
            if close is not None:
                close()
