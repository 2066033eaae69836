"""The network master's timeouts and policies (``modelctl teleop --master zenoh``).

Defaults and why:

- ``hold_timeout`` = 0.1 s: a reading older than this (its estimated age: one-way delay
  plus the time since it arrived), or no new reading for this long, and the arm holds as
  if the deadman were released. MoveIt Servo holds on a command older than its
  ``incoming_command_timeout`` of 0.1 s; at 0.1 s the PowerCube arm moving at its top
  joint speeds (0.42 rad/s base, URDF) travels at most 0.04 rad on an old command.
- ``halt_timeout`` = 1.0 s: no valid reading for this long and the session halts (cause
  ``link_down``). Ten hold timeouts: a link that is down for a second is down, not slow;
  the arm already stands still since the hold.
- ``connect_timeout`` = 60 s: how long the arm's side waits (holding) for the first
  reading before it halts.
- ``rearm`` = ``"edge"``: after a hold the deadman counts as released until a fresh
  reading arrives; the loop re-engages on that reading's deadman like on any press: the
  strategy captures the master–slave offset again and the smoothing restarts from where
  the arm holds, so nothing jumps. ``"release"``: stricter, the operator must also
  release the deadman and press it again before the arm follows.

UR controllers (RTDE/servoj) and Franka's FCI stop the robot when a command misses its
1–2 ms cycle and flag a communication timeout after about 20 ms: those links are
dedicated real-time Ethernet to the controller at 500 Hz–1 kHz. The loop's own
``[loop] stale_timeout`` of 20 ms is that bound for a master on the arm's machine; a master
across a network (a UGV's radio link) cannot keep it, so the network master judges its
readings against the two timeouts above and hands the loop only readings it has judged.
"""

from __future__ import annotations

from dataclasses import dataclass

from modelctl.errors import InputError

REARM_POLICIES = ("edge", "release")


@dataclass(frozen=True)
class NetSettings:
    hold_timeout: float = 0.1
    halt_timeout: float = 1.0
    connect_timeout: float = 60.0
    rearm: str = "edge"

    def __post_init__(self) -> None:
        for name in ("hold_timeout", "halt_timeout", "connect_timeout"):
            v = getattr(self, name)
            if not (isinstance(v, (int, float)) and v > 0 and v < 1e6):
                raise InputError(f"--{name.replace('_', '-')} {v!r} must be a positive "
                                 "number of seconds")
        if self.halt_timeout <= self.hold_timeout:
            raise InputError(f"--halt-timeout {self.halt_timeout:g} s must be longer than "
                             f"--hold-timeout {self.hold_timeout:g} s (hold first, then halt)")
        if self.rearm not in REARM_POLICIES:
            raise InputError(f"--rearm {self.rearm!r}: choose one of "
                             f"{', '.join(REARM_POLICIES)}")
