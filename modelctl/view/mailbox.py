"""A one-slot mailbox in shared memory between the loop (writer) and the view process
(reader): the latest state wins, older ones are dropped, nobody ever waits.

A sequence lock: the writer makes the counter odd, writes the slot, makes it even again;
the reader copies the slot and keeps the copy only if the counter was even and unchanged
across the copy (else it tries again a bounded number of times and keeps its last good
copy). The writer does two counter stores and one ``np.copyto``: no lock, no system call,
no allocation, so a stalled or dead view process cannot slow the loop.
"""

from __future__ import annotations

import contextlib
from multiprocessing import shared_memory

import numpy as np


class Mailbox:
    """Slot of ``size`` float64 values plus the counter (element 0). ``create=True`` makes
    it (the loop's side); otherwise it attaches to ``name`` (the view's side)."""

    def __init__(self, size: int, name: str | None = None, create: bool = False) -> None:
        self.size = size
        nbytes = (size + 1) * 8
        self._shm = shared_memory.SharedMemory(name=name, create=create, size=nbytes)
        self._owner = create
        buf = np.ndarray((size + 1,), dtype=np.float64, buffer=self._shm.buf)
        self._seq = buf[:1]
        self.slot = buf[1:]
        if create:
            buf[:] = 0.0
        self.writes = 0

    @property
    def name(self) -> str:
        return self._shm.name

    def write(self, values: np.ndarray) -> None:
        """Publish ``values`` (length :attr:`size`); never blocks."""
        seq = self._seq
        seq[0] += 1.0                     # odd: being written
        np.copyto(self.slot, values)
        seq[0] += 1.0                     # even: complete
        self.writes += 1

    def read(self, out: np.ndarray, tries: int = 8) -> int:
        """Copy the latest complete state into ``out``; return its sequence number
        (0: nothing written yet, -1: no consistent copy in ``tries``; ``out`` unchanged)."""
        scratch = np.empty_like(out)
        for _ in range(tries):
            s1 = float(self._seq[0])
            if s1 % 2.0:
                continue
            np.copyto(scratch, self.slot)
            if float(self._seq[0]) == s1:
                out[:] = scratch
                return int(s1)
        return -1

    def close(self) -> None:
        # drop the numpy views before closing the mapping they point into
        self._seq = self.slot = None  # type: ignore[assignment]
        with contextlib.suppress(Exception):
            self._shm.close()
        if self._owner:
            with contextlib.suppress(Exception):
                self._shm.unlink()
