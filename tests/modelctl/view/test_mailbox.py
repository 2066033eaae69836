"""The one-slot shared-memory mailbox: latest wins, never a torn state, the writer never
waits for the reader (also when the reader's process is stopped)."""

from __future__ import annotations

import multiprocessing as mp
import os
import signal
import time
from typing import Any

import numpy as np
from hypothesis import given
from hypothesis import strategies as st

from modelctl.view.mailbox import Mailbox


def _writer(name: str, size: int, seconds: float, stop: Any) -> None:
    box = Mailbox(size, name=name)
    v = np.zeros(size)
    end = time.monotonic() + seconds
    k = 0
    while time.monotonic() < end and not stop.is_set():
        k += 1
        v[:] = k
        box.write(v)
    box.close()


def _idle_reader(name: str, size: int) -> None:
    box = Mailbox(size, name=name)
    out = np.zeros(size)
    while True:
        box.read(out)
        time.sleep(0.01)


@given(st.lists(st.lists(st.floats(allow_nan=False, width=64), min_size=4, max_size=4),
                min_size=1, max_size=20))
def test_latest_state_wins(states: list[list[float]]) -> None:
    box = Mailbox(4, create=True)
    try:
        out = np.full(4, -1.0)
        assert box.read(out) == 0                       # nothing written yet
        for s in states:
            box.write(np.asarray(s))
        seq = box.read(out)
        assert seq == 2 * len(states)
        assert out.tolist() == states[-1]
    finally:
        box.close()


def test_a_reader_never_sees_a_torn_state() -> None:
    size = 4096                                          # a copy long enough to interleave
    box = Mailbox(size, create=True)
    ctx = mp.get_context("spawn")
    stop = ctx.Event()
    p = ctx.Process(target=_writer, args=(box.name, size, 120.0, stop))
    p.start()
    try:
        out = np.zeros(size)
        start = time.monotonic() + 60.0                 # the process starts slowly when loaded
        while box.read(out) <= 0 and time.monotonic() < start:
            time.sleep(0.01)
        good = 0
        end = time.monotonic() + 1.0
        while time.monotonic() < end:
            if box.read(out) > 0:
                assert out.min() == out.max()            # one state, never two mixed
                good += 1
        assert good > 10
    finally:
        stop.set()
        p.join(30)
        if p.is_alive():
            p.terminate()
        box.close()


def test_the_writer_does_not_wait_for_a_stopped_reader() -> None:
    box = Mailbox(64, create=True)
    ctx = mp.get_context("spawn")
    p = ctx.Process(target=_idle_reader, args=(box.name, 64), daemon=True)
    p.start()
    try:
        time.sleep(0.5)
        os.kill(p.pid, signal.SIGSTOP)                   # the view process is stalled
        v = np.arange(64.0)
        worst = 0.0
        for k in range(5000):
            v[0] = k
            t0 = time.perf_counter()
            box.write(v)
            worst = max(worst, time.perf_counter() - t0)
        # bounded: a few µs each; 20 ms allows for a loaded machine's scheduler
        assert worst < 0.02
        out = np.zeros(64)
        assert box.read(out) == 2 * 5000 and out[0] == 4999
    finally:
        os.kill(p.pid, signal.SIGCONT)
        p.terminate()
        p.join(5)
        box.close()
