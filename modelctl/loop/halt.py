"""Why a session stopped the arm: one exception type with a cause and a one-line text."""

from __future__ import annotations


class Halt(Exception):  # noqa: N818  (a stop, not an error class)
    """The loop halted the arm. ``cause`` is a short machine-readable code (``stale_master``,
    ``bad_master``, ``master_error``, ``driver``, ``tracking``, ``deadline``, ``monitor``,
    ``interrupted``, ``error``); the message is one line naming what happened."""

    def __init__(self, cause: str, message: str) -> None:
        super().__init__(message)
        self.cause = cause

    @property
    def message(self) -> str:
        return str(self.args[0])
