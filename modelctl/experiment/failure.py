"""A trial that raised instead of giving a result, on any backend.

:class:`TrialFailedError` is what every backend of :mod:`modelctl.experiment.runner` raises
when a trial raised an error (a halt is not an error: it is a result). It lives here, apart
from the backends, so that the runner and the Ray backend both import it and neither
imports the other's internals: ``runner -> ray_backend -> failure``, one way.
"""

from __future__ import annotations

from collections.abc import Callable
from typing import TYPE_CHECKING

from modelctl.errors import ModelctlError

if TYPE_CHECKING:
    from modelctl.experiment.simulate import TrialResult, TrialSpec


class TrialFailedError(ModelctlError):
    """A trial raised an error (not a halt: a halt is a result)."""


def checked(spec: TrialSpec, fn: Callable[[TrialSpec], TrialResult]) -> TrialResult:
    """``fn(spec)`` in this process; a user-facing error or an OSError becomes a
    :class:`TrialFailedError` naming the trial (other exceptions are bugs: they propagate)."""
    try:
        return fn(spec)
    except (ModelctlError, OSError) as exc:
        raise TrialFailedError(f"trial {spec.name} failed: {exc}") from None


def failed_elsewhere(spec: TrialSpec, where: str, exc: BaseException) -> TrialFailedError:
    """The error of a trial that raised in another process (``where``: "in a worker
    process", "on Ray"): one line, the last line of the remote error's text."""
    lines = str(exc).strip().splitlines()
    text = f"{type(exc).__name__}: {lines[-1]}" if lines else type(exc).__name__
    return TrialFailedError(f"trial {spec.name} failed {where}: {text}")
