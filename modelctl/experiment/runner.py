"""Where the trials of a simulated study run: in this process, over local processes, on Ray.

- ``workers == 1`` (and no Ray): one after the other in this process.
- ``workers > 1``: a :class:`concurrent.futures.ProcessPoolExecutor` whose processes are
  started with the ``spawn`` method. Never ``fork``: the simulated arm runs threads and
  python-can's virtual bus, and a forked child of a process that has started them inherits
  locks held by threads that do not exist in the child. The workers ignore Ctrl-C (SIGINT
  reaches the whole process group); this process stops them on Ctrl-C or an error, and
  they end by themselves if it is killed.
- Ray (:mod:`modelctl.experiment.ray_backend`): one task per trial on a cluster.

Every backend runs the same :func:`~modelctl.experiment.simulate.run_trial` on the same
specs and hands back the results sorted by (grid point, participant, order), so the study
file does not depend on the backend, on the number of workers, or on which trial finished
first. As each trial finishes, in this process, it is recorded in the ``journal`` (if
given; :mod:`modelctl.experiment.journal`) and then ``on_result`` is called (the progress
bar). Trials the journal already holds are not run again: their results are the journal's.
"""

from __future__ import annotations

import concurrent.futures as cf
import multiprocessing
import multiprocessing.connection
import os
import signal
import threading
from collections.abc import Callable, Sequence
from concurrent.futures.process import BrokenProcessPool
from typing import TYPE_CHECKING

from modelctl.experiment.failure import TrialFailedError, checked, failed_elsewhere
from modelctl.experiment.simulate import TrialResult, TrialSpec, run_trial

if TYPE_CHECKING:
    from modelctl.experiment.journal import Journal

__all__ = ["START_METHOD", "TrialFailedError", "run_trials"]

#: the start method of the local worker processes (see the module docstring)
START_METHOD = "spawn"


def run_trials(specs: Sequence[TrialSpec], workers: int = 1, ray: str | None = None,
               on_result: Callable[[TrialResult], None] | None = None,
               journal: Journal | None = None) -> list[TrialResult]:
    """Run every spec the journal does not hold; all results sorted by (point, participant,
    order)."""
    callback = on_result or (lambda _r: None)
    kept = dict(journal.results) if journal is not None else {}
    todo = [spec for spec in specs if spec.key not in kept]

    def finished(result: TrialResult) -> None:
        if journal is not None:
            journal.record(result)
        callback(result)

    if not todo:
        results: list[TrialResult] = []
    elif ray is not None:
        from modelctl.experiment.ray_backend import run_on_ray

        results = run_on_ray(todo, ray, finished, workers)
    elif workers <= 1 or len(todo) <= 1:
        results = []
        for spec in todo:
            results.append(checked(spec, run_trial))
            finished(results[-1])
    else:
        results = _run_pool(todo, workers, finished)
    wanted = {spec.key for spec in specs}
    mine = [r for r in kept.values() if r.key in wanted]
    return sorted([*mine, *results], key=lambda r: r.key)


def _worker_init() -> None:
    """In each worker: ignore Ctrl-C (this process stops the workers), and end at once if
    this process dies (a kill gives it no chance to stop them; they would wait forever)."""
    signal.signal(signal.SIGINT, signal.SIG_IGN)
    parent = multiprocessing.parent_process()
    if parent is not None:
        threading.Thread(target=_exit_with, args=(parent.sentinel,), daemon=True,
                         name="parent-watch").start()


def _exit_with(sentinel: int) -> None:
    multiprocessing.connection.wait([sentinel])
    os._exit(1)


def _stop(pool: cf.ProcessPoolExecutor) -> None:
    """Drop the queued trials and end the running ones now (their results would come too
    late to be kept). ``terminate_workers`` exists from Python 3.14; before, the pool's
    processes (which ``shutdown`` forgets) are terminated one by one."""
    terminate = getattr(pool, "terminate_workers", None)
    if terminate is not None:
        terminate()
        return
    processes = list((getattr(pool, "_processes", None) or {}).values())
    pool.shutdown(wait=False, cancel_futures=True)
    for process in processes:
        if process.is_alive():
            process.terminate()


def _run_pool(specs: Sequence[TrialSpec], workers: int,
              callback: Callable[[TrialResult], None]) -> list[TrialResult]:
    context = multiprocessing.get_context(START_METHOD)
    results: list[TrialResult] = []
    pool = cf.ProcessPoolExecutor(max_workers=min(workers, len(specs)), mp_context=context,
                                  initializer=_worker_init)
    try:
        futures = {pool.submit(run_trial, spec): spec for spec in specs}
        for future in cf.as_completed(futures):
            spec = futures[future]
            try:
                result = future.result()
            except BrokenProcessPool:
                raise TrialFailedError("a worker process ended abruptly (killed, or out of "
                                       "memory) while trials ran") from None
            except Exception as exc:
                raise failed_elsewhere(spec, "in a worker process", exc) from None
            results.append(result)
            callback(result)
    except BaseException:
        # an error or Ctrl-C: the finished trials are kept (journal); stop the others
        _stop(pool)
        raise
    pool.shutdown(wait=True)
    return results
