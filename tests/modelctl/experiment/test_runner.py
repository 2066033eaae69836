"""The local worker processes of a simulated study end with the process that started them,
even when it is killed (SIGKILL leaves it no chance to stop them)."""

from __future__ import annotations

import signal
import subprocess
import sys

_STUDY = """
import concurrent.futures as cf, multiprocessing, os, time
from modelctl.experiment.runner import START_METHOD, _worker_init

pool = cf.ProcessPoolExecutor(1, mp_context=multiprocessing.get_context(START_METHOD),
                              initializer=_worker_init)
print(pool.submit(os.getpid).result(), flush=True)
pool.submit(time.sleep, 300)        # the worker is busy when this process is killed
time.sleep(300)
"""


def test_workers_end_when_the_study_process_is_killed():
    child = subprocess.Popen([sys.executable, "-c", _STUDY], stdout=subprocess.PIPE,
                             stderr=subprocess.DEVNULL, text=True)
    try:
        worker = int(child.stdout.readline())
        child.send_signal(signal.SIGKILL)
        # the worker shares this pipe: it reaches its end only when the worker has ended
        rest, _ = child.communicate(timeout=60)
    finally:
        if child.poll() is None:
            child.kill()
            child.wait()
    assert child.returncode == -signal.SIGKILL and worker > 0 and rest == ""
