"""Errors of the PowerCube driver and simulator.

Every error is a :class:`modelctl.seams.DeviceError` (the neutral contract module, so the
driver depends on no other part of modelctl): its message is one line that names the
module, the command and what to do next, so the command line can print it and exit 2.
Faults seen on the bus (missing replies, module errors) end in a halted arm before they are
raised; see ``docs/powercube-driver.md``.
"""

from __future__ import annotations

from modelctl.seams import DeviceError


class PowerCubeError(DeviceError):
    """Base class of every PowerCube driver error."""


class InitStringError(PowerCubeError, ValueError):
    """A vendor init string (``"ESD:2,1000"``) or a python-can configuration is malformed,
    or names a device type python-can cannot serve (protocol reference §7)."""


class BusOpenError(PowerCubeError):
    """python-can could not open the requested interface/channel."""


class BusError(PowerCubeError):
    """Sending failed, or the bus reported a CAN error frame."""


class CommandError(PowerCubeError, ValueError):
    """A command was refused on the host before anything was sent (NaN, wrong count, bad id,
    bad step time)."""


class LimitError(CommandError):
    """A position (or other value) lies outside the host-side limits; nothing was sent."""


class GripperLimitError(LimitError):
    """A gripper opening outside 1.0 mm … 60.0 mm was refused before sending (thesis
    Appendix 1: below 1.0 mm the gripper errors and may need a power cycle)."""


class ReplyError(PowerCubeError):
    """A request/reply exchange went wrong (protocol reference §6.1)."""

    def __init__(self, message: str, module: int | None = None, command: str = "") -> None:
        super().__init__(message)
        self.module = module
        self.command = command


class ReplyTimeout(ReplyError):  # noqa: N818  (the name the issue asks for)
    """No reply within the timeout, after one retry."""


class UnexpectedReply(ReplyError):  # noqa: N818
    """A frame from a module that matches no outstanding request, or a reply with the wrong
    content (wrong length, a SET acknowledgement without the 0x64 byte)."""


class LateReply(UnexpectedReply):
    """A reply arrived after its request had timed out: request/reply pairing can no longer
    be trusted (the protocol has no sequence numbers, reference §6.1)."""


class ModuleFault(PowerCubeError):  # noqa: N818
    """A module reports ERROR (or HALT) in its state word; it refuses motion until RESET."""

    def __init__(self, message: str, module: int | None = None, state: int = 0) -> None:
        super().__init__(message)
        self.module = module
        self.state = state


class NeedsPowerCycle(ModuleFault):
    """A fault that RESET cannot clear (power-amplifier faults, CPU overload, the
    0x08000000 bit; reference §5.1, §9.4): switch the arm's power off and on."""


class WaitTimeout(PowerCubeError):  # noqa: N818
    """A wait loop (motion end, homing end) did not finish in time."""


class ArmHalted(PowerCubeError):  # noqa: N818
    """The driver halted the arm after a fault and refuses motion until ``recover()``."""


class HaltedByBus(PowerCubeError):  # noqa: N818  (a stop, not a fault of the driver)
    """Another node on the bus (the independent bus monitor, an emergency-stop node)
    broadcast HALT; the driver latched and refuses motion until ``recover()``."""
