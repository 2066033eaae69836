"""The errors modelctl raises on bad input.

Every error a user can cause (a bad file, a wrong joint count, a NaN) is a
:class:`ModelctlError`. Its message is one line that names the problem and the fix; the
command line prints exactly that line and exits with code 2.
"""

from __future__ import annotations


class ModelctlError(Exception):
    """Base class of all user-facing errors (bad input, bad configuration)."""


class ConfigError(ModelctlError, ValueError):
    """A configuration file (TOML beside the URDF) is missing, malformed or inconsistent."""


class URDFError(ModelctlError, ValueError):
    """A URDF file is missing, malformed, or does not describe what the caller needs."""


class InputError(ModelctlError, ValueError):
    """A numeric input is malformed: wrong length, NaN or infinite values."""


class Unreachable(ModelctlError, ValueError):  # noqa: N818  (the name the issue asks for)
    """An inverse-kinematics target lies outside the reachable workspace."""


class SingularConfiguration(ModelctlError, ValueError):  # noqa: N818
    """A Jacobian inverse was asked for at (or numerically at) a singular configuration."""
