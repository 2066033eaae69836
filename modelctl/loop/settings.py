"""``[loop]`` of the teleoperation settings beside the URDF (``robot.teleop.toml``)."""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path
from typing import Any

from hardware.priority import POLICIES
from modelctl.config import _Table
from modelctl.errors import ConfigError


@dataclass(frozen=True)
class LoopSettings:
    """The loop's rate and its fail-safe bounds (SI units).

    ``stale_timeout``: a master reading older than this halts the arm (default 20 ms, the
    receive timeout of UR and Franka controllers; the Omni is read at 1 kHz).
    ``tracking_error``: a measured joint further than this from where it was sent halts
    the arm (a blocked arm or a lagging module); rad (or m).
    ``deadline_misses``: consecutive missed deadlines (real time only) that halt the arm.
    ``blend_time``: after start-up the first commands blend in from the measured position
    over this time, s.
    ``scheduling``: on the real clock, the priority the loop, the simulated modules' wire
    and the bus monitor ask for: ``"fifo"`` (the real-time FIFO policy, else lower nice
    values; the default), ``"nice"`` (lower nice values) or ``"normal"``
    (:mod:`hardware.priority`); the summary says what was granted.
    """

    rate_hz: float = 100.0
    stale_timeout: float = 0.02
    tracking_error: float = 0.15
    deadline_misses: int = 5
    blend_time: float = 1.0
    #: time after the task is finished (or the operator is done) before the session ends, s
    settle_time: float = 1.0
    scheduling: str = "fifo"

    @property
    def period(self) -> float:
        return 1.0 / self.rate_hz

    @classmethod
    def from_table(cls, data: dict[str, Any] | None, path: Path | None) -> LoopSettings:
        if data is None:
            return cls()
        where = path or Path("<teleop settings>")
        t = _Table(where, "loop", data)
        out = cls(rate_hz=t.number_or("rate_hz", 100.0, positive=True),
                  stale_timeout=t.number_or("stale_timeout", 0.02, positive=True),
                  tracking_error=t.number_or("tracking_error", 0.15, positive=True),
                  deadline_misses=t.integer_or("deadline_misses", 5, minimum=1),
                  blend_time=t.number_or("blend_time", 1.0, minimum=0.0),
                  settle_time=t.number_or("settle_time", 1.0, minimum=0.0),
                  scheduling=t.choice_or("scheduling", "fifo", POLICIES))
        t.done()
        if out.rate_hz > 2000:
            raise ConfigError(f"{where}: [loop] rate_hz = {out.rate_hz} is above 2000 Hz; "
                              "the PowerCube bus cannot carry it (see modelctl sim-arm)")
        return out
