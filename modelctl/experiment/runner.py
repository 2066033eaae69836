"""Where the trials of a simulated study run: in this process, over local processes, on Ray.

- ``workers == 1`` (and no Ray): one after the other in this process.
- ``workers > 1``: a :class:`concurrent.futures.ProcessPoolExecutor` whose processes are
  started with the ``spawn`` method. Never ``fork``: the simulated arm runs threads and
  python-can's virtual bus, and a forked child of a process that has started them inherits
  locks held by threads that do not exist in the child.
- Ray (:mod:`modelctl.experiment.ray_backend`): one task per trial on a cluster.

Every backend runs the same :func:`~modelctl.experiment.simulate.run_trial` on the same
specs and hands back the results sorted by (grid point, participant, order), so the study
file does not depend on the backend, on the number of workers, or on which trial finished
first. ``on_result`` is called in this process as each trial finishes (the progress bar).
"""

from __future__ import annotations

import concurrent.futures as cf
import multiprocessing
from collections.abc import Callable, Sequence

from modelctl.errors import ModelctlError
from modelctl.experiment.simulate import TrialResult, TrialSpec, run_trial

#: the start method of the local worker processes (see the module docstring)
START_METHOD = "spawn"


class TrialFailedError(ModelctlError):
    """A trial raised an error (not a halt: a halt is a result)."""


def run_trials(specs: Sequence[TrialSpec], workers: int = 1, ray: str | None = None,
               on_result: Callable[[TrialResult], None] | None = None) -> list[TrialResult]:
    """Run every spec; the results sorted by (point, participant, order)."""
    callback = on_result or (lambda _r: None)
    if ray is not None:
        from modelctl.experiment.ray_backend import run_on_ray

        results = run_on_ray(specs, ray, callback, workers)
    elif workers <= 1 or len(specs) <= 1:
        results = []
        for spec in specs:
            results.append(_checked(spec, run_trial))
            callback(results[-1])
    else:
        results = _run_pool(specs, workers, callback)
    return sorted(results, key=lambda r: r.key)


def _checked(spec: TrialSpec, fn: Callable[[TrialSpec], TrialResult]) -> TrialResult:
    try:
        return fn(spec)
    except (ModelctlError, OSError) as exc:
        raise TrialFailedError(f"trial {spec.name} failed: {exc}") from None


def _run_pool(specs: Sequence[TrialSpec], workers: int,
              callback: Callable[[TrialResult], None]) -> list[TrialResult]:
    context = multiprocessing.get_context(START_METHOD)
    results: list[TrialResult] = []
    pool = cf.ProcessPoolExecutor(max_workers=min(workers, len(specs)), mp_context=context)
    try:
        futures = {pool.submit(run_trial, spec): spec for spec in specs}
        for future in cf.as_completed(futures):
            spec = futures[future]
            try:
                result = future.result()
            except Exception as exc:
                raise TrialFailedError(f"trial {spec.name} failed in a worker process: "
                                       f"{type(exc).__name__}: {exc}") from None
            results.append(result)
            callback(result)
    except BaseException:
        # an error or Ctrl-C: drop the queued trials and do not wait for the running ones
        pool.shutdown(wait=False, cancel_futures=True)
        raise
    pool.shutdown(wait=True)
    return results
