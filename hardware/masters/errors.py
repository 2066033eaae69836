"""Errors of the master devices.

Both derive from the neutral :class:`modelctl.seams.DeviceError` (``hardware.masters``
depends on no other part of modelctl than ``modelctl.seams`` and the pure-numpy
``modelctl.kinematics.omni``). Every message is one line naming the device or file, the
problem and the fix, so the command line can print it as it is and exit 2.
"""

from __future__ import annotations

from modelctl.seams import DeviceError


class MasterError(DeviceError):
    """Base class of every master-device error."""


class MasterUnavailableError(MasterError):
    """A master cannot be opened: its library or driver is missing, or the device does
    not answer (the Omni without the OpenHaptics runtime, no first reading)."""


class MasterInputError(MasterError, ValueError):
    """Bad input to a master: a malformed replay file, an unknown ``--master`` kind, a
    joint vector of the wrong length or with NaN. Also a ``ValueError``, so callers that
    treat bad input as ``ValueError`` catch it too."""
