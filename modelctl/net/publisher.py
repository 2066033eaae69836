"""The operator's station: reads the master, publishes its readings, shows the arm's state.

:class:`OperatorStation` runs at ``rate_hz`` (1 kHz by default, the Omni's servo rate) on
the real clock: each tick it reads the master and puts a :class:`~.messages.Reading`
(sequence number, send time, joints, buttons, and the echo of the newest arm state for the
clock exchange) on ``<prefix>/master``. It subscribes to the arm's state, description and
end: it keeps the newest state (:attr:`state`), counts what it saw, and stops when the
arm's session ends (or after ``duration``).

With the scripted operator (``master="scripted"``) the person at this station sees the arm
only through the network: each new arm state feeds :meth:`ScriptedOperator.observe` with
the measured cutter tip, and a mirror of the task (:class:`~modelctl.scene.task.TaskState`
of the same scene file) is set from the state's per-station progress, so the operator
knows which wires are cut. The station trusts nothing of that for safety: the arm's side
judges every reading itself.
"""

from __future__ import annotations

import contextlib
import math
import threading
import time
from collections.abc import Callable
from typing import Any

import numpy as np

from modelctl.clock import RealClock
from modelctl.net.faults import FaultPlan, FaultShim
from modelctl.net.link import LinkOptions, open_session
from modelctl.net.messages import (
    FALLEN,
    FORFEITED,
    KNOCKED,
    OPERATOR_DONE,
    RED_CUT,
    ArmState,
    MessageError,
    decode_json,
    decode_state,
    encode_reading,
)
from modelctl.scene.task import TaskState


def mirror_progress(task: TaskState, progress: bytes, black_cut: bytes) -> None:
    """Set ``task`` (the operator's mirror) from an arm state's per-station progress."""
    for k, pr in enumerate(task.progress[:len(progress)]):
        b = progress[k]
        pr.red_cut = bool(b & RED_CUT)
        pr.lost = "knocked" if b & KNOCKED else ("forfeited" if b & FORFEITED else None)
        task.standing[k] = not b & FALLEN
        pr.black_cut = [i for i in range(8) if k < len(black_cut) and black_cut[k] >> i & 1]


class OperatorStation:
    """``master``: a :class:`~modelctl.seams.Master` on ``clock`` (a ScriptedOperator is
    fed the arm's state); ``task``: the scripted operator's mirror of the task (or None);
    ``faults``: a fault plan between the stations (tests)."""

    def __init__(self, master: Any, link: LinkOptions, *, clock: Any = None,
                 task: TaskState | None = None, rate_hz: float = 1000.0,
                 faults: FaultPlan | None = None, session: Any = None,
                 on_state: Callable[[ArmState], None] | None = None) -> None:
        import zenoh

        self.master = master
        self.link = link
        self.clock = clock or RealClock()
        self.task = task
        self.rate_hz = rate_hz
        self.on_state = on_state
        self._own_session = session is None
        self.session = session if session is not None else open_session(link)
        self._pub = self.session.declare_publisher(
            link.key("master"), congestion_control=zenoh.CongestionControl.DROP,
            priority=zenoh.Priority.REAL_TIME, express=True)
        plan = faults or FaultPlan()
        self.out = FaultShim(plan, self._pub.put)
        # the return path gets the same delay (a symmetric link), not the other faults
        self.back = FaultShim(plan, self._take_state, faults=False)
        self._inbox: list[tuple[float, bytes]] = []
        self._lock = threading.Lock()
        self._subs = [
            self.session.declare_subscriber(link.key("arm/state"), self._on_state),
            self.session.declare_subscriber(link.key("arm/info"), self._on_info),
            self.session.declare_subscriber(link.key("arm/end"), self._on_end),
        ]
        self.seq = 0
        self.state: ArmState | None = None
        self.info: dict[str, Any] | None = None
        self.end: dict[str, Any] | None = None
        self.states = 0
        self.bad_messages = 0
        self._echo_seq = -1
        self._echo_t = math.nan
        self._stop = threading.Event()

    # -- subscribers (Zenoh threads): queue, the station's loop takes them ---------------
    def _on_state(self, sample: Any) -> None:
        with self._lock:
            self._inbox.append((self.clock.now(), sample.payload.to_bytes()))

    def _on_info(self, sample: Any) -> None:
        try:
            self.info = decode_json(sample.payload.to_bytes(), "arm info")
        except MessageError:
            self.bad_messages += 1

    def _on_end(self, sample: Any) -> None:
        try:
            self.end = decode_json(sample.payload.to_bytes(), "arm end")
        except MessageError:
            self.bad_messages += 1

    def _take_state(self, item: tuple[float, bytes]) -> None:
        """A state delivered (after the shim's delay): echo it, show it, let the operator
        see it."""
        _, data = item
        try:
            st = decode_state(data)
        except MessageError:
            self.bad_messages += 1
            return
        if self.state is not None and st.seq <= self.state.seq:
            return
        now = self.clock.now()
        self.state = st
        self.states += 1
        self._echo_seq, self._echo_t = st.seq, now
        if self.task is not None:
            mirror_progress(self.task, st.progress, st.black_cut)
        observe = getattr(self.master, "observe", None)
        if observe is not None:
            observe(now, st.tip)
        if self.on_state is not None:
            self.on_state(st)

    # -- the station's loop --------------------------------------------------------------
    def step(self) -> None:
        """One tick: take the arrived states, read the master, publish the reading."""
        now = self.clock.now()
        if self._inbox:
            with self._lock:
                arrived, self._inbox = self._inbox, []
            for t_recv, data in arrived:
                self.back.push(t_recv, (t_recv, data))
        self.back.pump(now)
        ms = self.master.read()
        t = self.clock.now()
        flags = OPERATOR_DONE if getattr(self.master, "done", False) else 0
        self.out.push(t, encode_reading(self.seq, t, ms.joints, ms.buttons, self._echo_seq,
                                        self._echo_t, flags))
        self.seq += 1
        self.out.pump(t)

    def run(self, duration: float | None = None, until_end: bool = True,
            linger: float = 0.5) -> str:
        """Publish until the arm's session ends (``until_end``), ``duration`` s pass, the
        master ends (a replay), or :meth:`stop`. Returns why it stopped."""
        period = 1.0 / self.rate_hz
        clock = self.clock
        t0 = clock.now()
        next_t = t0
        why = "stopped"
        while not self._stop.is_set():
            self.step()
            now = clock.now()
            if until_end and self.end is not None:
                why = "arm_ended"
                break
            if duration is not None and now - t0 >= duration:
                why = "duration"
                break
            if getattr(self.master, "ended", False):
                why = "master_ended"
                break
            next_t += period
            if next_t < now - 10 * period:       # far behind: do not catch up in a burst
                next_t = now
            clock.sleep_until(next_t)
        # keep taking the arm's state a little (its end may still be on the way)
        stop_at = time.monotonic() + (linger if self.end is None and until_end else 0.0)
        while self.end is None and time.monotonic() < stop_at:
            time.sleep(0.01)
        return why

    def stop(self) -> None:
        self._stop.set()

    def summary(self) -> dict[str, Any]:
        st = self.state
        return {"readings_published": self.seq, "states_received": self.states,
                "bad_messages": self.bad_messages, "faults": self.out.counts(),
                "arm_end": self.end,
                "last_state": None if st is None else {
                    "loop_t": st.loop_t, "cycles": st.cycles, "link": st.link_state,
                    "holding": st.holding, "unsafe_commands": st.unsafe_commands,
                    "wires_cut": sum(1 for b in st.progress if b & RED_CUT),
                    "tip": np.round(st.tip, 4).tolist()}}

    def close(self) -> None:
        for s in self._subs:
            with contextlib.suppress(Exception):
                s.undeclare()
        if self._own_session:
            with contextlib.suppress(Exception):
                self.session.close()
