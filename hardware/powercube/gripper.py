"""``Gripper``: the linear gripper module (thesis Appendix 1), the arm's cutter.

Openings in metres, 1.0 … 60.0 mm, commanded with ``moveRamp`` as the thesis says; a cut is
close-then-reopen, blocking or advanced one state read per control cycle. It uses the public
API of :class:`~.driver.PowerCube` only.
"""

from __future__ import annotations

from . import protocol as p
from .driver import PowerCube
from .errors import PowerCubeError


class Gripper:
    """The linear gripper module: openings in metres, 1.0 … 60.0 mm (thesis Appendix 1),
    commanded with ``moveRamp`` as the thesis says."""

    def __init__(self, driver: PowerCube, module: int, *, vel: float, acc: float,
                 close_m: float, open_m: float, motion_timeout: float) -> None:
        self.driver = driver
        self.module = module
        self.vel = vel
        self.acc = acc
        self.close_m = driver.check_position(module, close_m)
        self.open_m = driver.check_position(module, open_m)
        self.motion_timeout = motion_timeout
        self._phase: str | None = None
        self._target = 0.0
        self._deadline = 0.0

    def position(self) -> float:
        """Current opening, m."""
        return self.driver.position(self.module)

    def move(self, opening: float, vel: float | None = None, acc: float | None = None) -> None:
        """``PCube_moveRamp(pos, vel, acc)`` to ``opening`` m; refused before sending below
        1.0 mm or above 60.0 mm (:class:`GripperLimitError`)."""
        self.driver.move_ramp(self.module, opening, vel or self.vel, acc or self.acc)
        if self.module in self.driver.queued_moves:
            self.driver.start_motion([self.module], "the gripper move")
        self._target = float(opening)

    def wait(self, timeout: float | None = None) -> None:
        """Wait until the gripper stops moving (thesis Appendix 1's loop)."""
        self.driver.wait_motion_end([self.module], timeout or self.motion_timeout)

    def cut(self, wait: bool = True) -> None:
        """Close the cutter and reopen it (thesis §9.1: the blue stylus button). ``wait``:
        block until done; otherwise start it and let :meth:`poll` (called by
        :meth:`PowerCubeArm.send` every cycle) advance it."""
        if wait:
            self.move(self.close_m)
            self.wait()
            self.move(self.open_m)
            self.wait()
            return
        if self._phase is None:
            self.move(self.close_m)
            self._phase = "closing"
            self._deadline = self.driver.clock.now() + self.motion_timeout

    @property
    def cutting(self) -> bool:
        """A non-blocking cut is in progress."""
        return self._phase is not None

    def _arrived(self) -> bool:
        info = self.driver.info.get(self.module)
        if info is not None and p.supports_pos_state_dio(info.version):
            pos, short, _ = self.driver.pos_state_dio(self.module)
            if short & p.ShortState.NOT_OK:
                self.driver.check_not_ok(self.module)
            return not short & p.ShortState.MOTION and abs(pos - self._target) < 5e-4
        word = self.driver.state(self.module)
        self.driver.raise_if_fault(self.module, word)
        return p.motion_finished(word)

    def poll(self) -> None:
        """Advance a non-blocking cut by one state read."""
        if self._phase is None:
            return
        if not self._arrived():
            if self.driver.clock.now() > self._deadline:
                self._phase = None
                self.driver.halt_all("gripper cut did not finish in time")
                raise PowerCubeError(f"gripper (module {self.module}) did not finish the cut "
                                     f"within {self.motion_timeout} s; the arm was halted")
            return
        if self._phase == "closing":
            self.move(self.open_m)
            self._phase = "opening"
            self._deadline = self.driver.clock.now() + self.motion_timeout
        else:
            self._phase = None
