"""Options of the PowerCube driver, its counters and its default clock.

Each option is a point the protocol reference leaves open (marked there C*, D, I or U) or a
timing the proven drivers use; ``docs/powercube-driver.md`` gives the source of each default.
"""

from __future__ import annotations

import math
import time
from dataclasses import dataclass

from . import budget
from .errors import CommandError


class WallClock:
    """The default clock of the driver's waits and timestamps: ``time.monotonic`` and
    ``time.sleep``. A simulation passes its own (``now()``, ``sleep(s)``) so that motion
    waits, recovery waits and timestamps follow simulated time. Reply timeouts and retry
    windows concern the wire: they run on the transport's clock (``Transport.now``, the
    bus's ``wire_time`` where it has one), not on this one."""

    def now(self) -> float:
        return time.monotonic()

    def sleep(self, seconds: float) -> None:
        if seconds > 0:
            time.sleep(seconds)


@dataclass(frozen=True)
class DriverOptions:
    """Behaviour the protocol reference leaves open (each marked there C*, D, I or U).

    ``timeout``: per-attempt reply timeout, s (ref §6.3: 20–50 ms with one retry, I).
    ``retries``: 1 = one resynchronised resend after a timeout, 0 = none.
    ``broadcast_dlc``: 2 = ``[cmd, 00]`` (libm5api) or 1 = ``[cmd]`` (KTH, RobWork),
    ref §2.1 D. ``strict_acks``: also require the 0x64 byte of SET/simple-motion ACKs
    (False by default: libm5api checks bytes 0–1 only, RobWork's data check is commented
    out, KTH checks it only after writing 0x45/0x46; a reply without it is logged).
    ``strict_replies``: an unexpected frame from one of our modules is an error (True) or is
    logged and dropped as libm5api does (False). ``error_frames``: "halt" or "log" on a CAN
    error frame. ``kernel_filters``: install python-can receive filters (None: all but the
    virtual interface). ``load_limit``: warn above this fraction of the bus-limited rate.
    ``retry_window``: a second retry for the same module within this many seconds means its
    replies are persistently late or lost, which is a fault (see docs/powercube-driver.md).
    ``halt_wait`` / ``reset_wait``: recovery waits, s, on the driver's clock: HALT, wait,
    RESET, wait, read the states (the IPA driver's ``Recover``: 0.5 s each, "time for
    reboot").
    """

    timeout: float = 0.03
    retries: int = 1
    broadcast_dlc: int = 2
    strict_acks: bool = False
    strict_replies: bool = True
    error_frames: str = "halt"
    kernel_filters: bool | None = None
    load_limit: float = budget.DEFAULT_LOAD_LIMIT
    poll_interval: float = 0.01
    retry_window: float = 1.0
    halt_wait: float = 0.5
    reset_wait: float = 0.5

    def __post_init__(self) -> None:
        if not (math.isfinite(self.timeout) and self.timeout > 0):
            raise CommandError(f"reply timeout {self.timeout!r} s must be a positive number")
        if self.retries not in (0, 1):
            raise CommandError("retries must be 0 or 1 (one resynchronised resend)")
        if self.broadcast_dlc not in (1, 2):
            raise CommandError("broadcast_dlc must be 1 or 2 (protocol reference §2.1)")
        if self.error_frames not in ("halt", "log"):
            raise CommandError("error_frames must be 'halt' or 'log'")
        for name in ("halt_wait", "reset_wait"):
            value = getattr(self, name)
            if not (math.isfinite(value) and 0 <= value <= 10):
                raise CommandError(f"{name} {value!r} s must be in 0 … 10 s")


@dataclass
class DriverStats:
    """Counters of the driver's exchanges, for logs and the benchmark."""

    requests: int = 0
    retries: int = 0
    unexpected: int = 0
    late: int = 0
    state_frames: int = 0
    error_frames: int = 0
    clamped: int = 0
    halts: int = 0
    lenient_acks: int = 0
