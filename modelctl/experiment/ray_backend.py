"""Running the trials of a simulated study on a Ray cluster (optional extra ``ray``).

``--ray ADDRESS`` connects to a running cluster (``ray start --head`` on one machine,
``ray start --address HEAD:6379`` on the others; ADDRESS is ``HEAD:6379`` or ``auto``);
``--ray local`` starts a cluster on this machine for the run (``--workers`` CPUs, or all)
and stops it afterwards. Each trial is one Ray task of one CPU running
:func:`~modelctl.experiment.simulate.run_trial`; Ray starts its worker processes fresh
(never forked from this one), so the simulated arm's threads are safe there.

Every node needs the same modelctl installed (``pip install 'modelctl[ray]'``, same
version) with its dependencies; only the trial specs and results travel. Ray's usage
statistics are switched off (``RAY_USAGE_STATS_ENABLED=0``) unless the user set them.
"""

from __future__ import annotations

import contextlib
import os
from collections.abc import Callable, Sequence
from typing import Any

from modelctl.errors import InputError
from modelctl.experiment.failure import failed_elsewhere
from modelctl.experiment.simulate import TrialResult, TrialSpec, run_trial

INSTALL_HINT = "install the optional extra: pip install 'modelctl[ray]'"


def import_ray() -> Any:
    try:
        import ray
    except ImportError:
        raise InputError(f"--ray needs the Ray package, which is not installed: "
                         f"{INSTALL_HINT}") from None
    return ray


def run_on_ray(specs: Sequence[TrialSpec], address: str,
               callback: Callable[[TrialResult], None], workers: int = 1) -> list[TrialResult]:
    """Run every spec as a Ray task; results in the order they finish, each handed to
    ``callback`` as it arrives. On an error or Ctrl-C the unfinished tasks are cancelled."""
    ray = import_ray()
    os.environ.setdefault("RAY_USAGE_STATS_ENABLED", "0")
    started = False
    if not ray.is_initialized():
        kwargs: dict[str, Any] = {"include_dashboard": False, "log_to_driver": False,
                                  "configure_logging": False}
        try:
            if address == "local":
                ray.init(num_cpus=max(1, workers), **kwargs)
            else:
                ray.init(address=address, **kwargs)
        except Exception as exc:      # ConnectionError, RuntimeError, ValueError …
            where = "start a local Ray cluster" if address == "local" else \
                f"connect to the Ray cluster at {address!r}"
            raise InputError(f"cannot {where}: {type(exc).__name__}: "
                             f"{str(exc).splitlines()[0] if str(exc) else ''}") from None
        started = True
    try:
        task = ray.remote(num_cpus=1, max_retries=0)(run_trial)
        pending = {task.remote(spec): spec for spec in specs}
        results: list[TrialResult] = []
        try:
            while pending:
                ready, _ = ray.wait(list(pending), num_returns=1)
                for ref in ready:
                    spec = pending.pop(ref)
                    try:
                        result = ray.get(ref)
                    except Exception as exc:
                        raise failed_elsewhere(spec, "on Ray", exc) from None
                    results.append(result)
                    callback(result)
        except BaseException:
            # an error or Ctrl-C: the finished trials are kept (journal); on a cluster that
            # outlives this process the others would run on for nothing
            for ref in pending:
                with contextlib.suppress(Exception):
                    ray.cancel(ref, force=True)
            raise
        return results
    finally:
        if started:
            ray.shutdown()
