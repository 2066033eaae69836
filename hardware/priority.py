"""Scheduling priority of the processes of a real-time session (the loop, the simulated
modules' wire, the bus monitor): operating-system policy, beside the devices it serves.

A 100 Hz cycle whose exchange with the arm needs a few milliseconds of other processes'
time (the simulated modules' wire, the bus monitor) misses deadlines when busy processes
hold the cores they need. :func:`raise_priority` gives each role of a session more than
ordinary work:

- ``"fifo"`` (the default): the real-time FIFO policy (``wire`` 30, ``loop`` 20,
  ``monitor`` 10), as robot controllers run their control threads (ros2_control's
  ``SCHED_FIFO``); where it is refused, a lower nice value instead;
- ``"nice"``: a lower nice value only (``wire`` −15, ``loop`` −10, ``monitor`` −5);
- ``"normal"``: leave the scheduling alone.

Measured on this project's 2-core machine with one or two busy processes beside a 3 s
session at 100 Hz (two runs each): FIFO held every deadline (critical path median
2.1–2.5 ms, max 2.8–10.8 ms); with nice values or none the session halted on missed
deadlines in 5 of 8 runs (critical path median 3.4–8.8 ms) (``docs/performance.md``,
"Real time"). ``sched_rt_runtime_us`` (by default 950,000 of every 1,000,000 µs) keeps a
runaway FIFO process from taking a whole core.

Each process asks once its start-up is done (the monitor's compiled kernels are built and
warmed first): compiling at a real-time priority would hold a core for seconds, and the
kernel's real-time throttling would then stall the other real-time threads on that core.
Threads and processes a role starts later begin at ordinary priority under FIFO
(``SCHED_RESET_ON_FORK``), so a view process or a library's worker threads never run at
the loop's priority; each role asks for its own (the 1 kHz servo thread asks as ``loop``).
Where the system refuses both (no root, no ``rtprio``/``nice`` limit) the session runs at
normal priority and its summary says so.
"""

from __future__ import annotations

import os
import threading

POLICIES = ("fifo", "nice", "normal")
#: FIFO priority of each role (see the module docstring)
FIFO_PRIORITY = {"wire": 30, "loop": 20, "monitor": 10}
#: nice value of each role
NICE = {"wire": -15, "loop": -10, "monitor": -5}


def raise_priority(role: str, policy: str = "fifo") -> str:
    """Give the calling thread the priority of ``role`` under ``policy``; returns what it
    got: ``"SCHED_FIFO 20"``, ``"nice -10"`` or ``"normal"``."""
    if role not in FIFO_PRIORITY:
        raise ValueError(f"priority role {role!r}: one of {sorted(FIFO_PRIORITY)}")
    if policy not in POLICIES:
        raise ValueError(f"scheduling policy {policy!r}: one of {', '.join(POLICIES)}")
    if policy == "normal":
        return current_priority()
    fifo = getattr(os, "SCHED_FIFO", None)
    if policy == "fifo" and fifo is not None:
        try:
            os.sched_setscheduler(0, fifo | getattr(os, "SCHED_RESET_ON_FORK", 0),
                                  os.sched_param(FIFO_PRIORITY[role]))
            return f"SCHED_FIFO {FIFO_PRIORITY[role]}"
        except (OSError, AttributeError):
            pass
    try:
        # setpriority on thread id 0 is the calling thread only (Linux: per-thread nice)
        os.setpriority(os.PRIO_PROCESS, 0, NICE[role])
    except OSError:
        return current_priority()
    return current_priority()


def current_priority() -> str:
    """The calling thread's policy, as :func:`raise_priority` reports it."""
    fifo = getattr(os, "SCHED_FIFO", None)
    reset = getattr(os, "SCHED_RESET_ON_FORK", 0)
    if fifo is not None and os.sched_getscheduler(0) & ~reset == fifo:
        return f"SCHED_FIFO {os.sched_getparam(0).sched_priority}"
    nice = os.getpriority(os.PRIO_PROCESS, 0)
    return f"nice {nice}" if nice else "normal"


class ThreadPriority:
    """Raises the priority of each thread that calls it, once per thread: for callbacks a
    library runs on threads of its own (Zenoh's subscriber threads) that take the
    interpreter lock the loop needs; at ordinary priority such a thread, preempted while
    it holds the lock, would stall the loop (priority inversion)."""

    def __init__(self, role: str, policy: str | None) -> None:
        self.role = role
        self.policy = policy
        self._local = threading.local()

    def __call__(self) -> None:
        if self.policy is not None and not getattr(self._local, "done", False):
            self._local.done = True
            raise_priority(self.role, self.policy)
