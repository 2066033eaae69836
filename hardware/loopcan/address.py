"""Where a loopcan channel lives: a Unix-domain socket, local to this machine.

A channel name without ``/`` (``arm``, ``modelctl-4711-0``) is a socket in Linux's
abstract namespace (no file to clean up, gone with the wire's process); a name with ``/``
is a socket file at that path.
"""

from __future__ import annotations

import re

import can

_NAME = re.compile(r"[A-Za-z0-9_.:-]{1,80}")


def socket_address(channel: object) -> str | bytes:
    """The ``AF_UNIX`` address of ``channel`` (raises ``CanInitializationError`` with the
    fix on a bad name)."""
    if not isinstance(channel, str) or not channel:
        raise can.CanInitializationError(
            f"loopcan channel {channel!r}: give a name (letters, digits, _ . : -) or a socket "
            "file path, e.g. channel='arm'")
    if "/" in channel:
        return channel
    if not _NAME.fullmatch(channel):
        raise can.CanInitializationError(
            f"loopcan channel {channel!r}: use letters, digits and _ . : - only (at most 80), "
            "or a socket file path")
    return b"\0modelctl-loopcan:" + channel.encode()
