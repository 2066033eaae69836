"""The arm's side publishes its state back to the operator's station (read-only).

:class:`StatePublisher` is a loop watcher (``LoopParts.watchers``): after every cycle it
packs an :class:`~modelctl.net.messages.ArmState` (measured and sent joints, cutter tip,
verdict, margins, per-station progress, the link's figures, and the echo of the reading the
loop used, for the clock exchange) into one reused buffer and puts it on
``<prefix>/arm/state`` (congestion control *drop*: it never waits for the network). Once
a second it also puts the description (``<prefix>/arm/info``: the names the state's
numbers refer to); :meth:`finish` puts the end of the session (``<prefix>/arm/end``).
Nothing the operator's station sends back can change what this side does.
"""

from __future__ import annotations

import math
import time
from typing import Any

import numpy as np

from modelctl.loop.teleop import STATUS_NAMES
from modelctl.net.messages import (
    ENGAGED,
    FALLEN,
    FORFEITED,
    HOLDING,
    KNOCKED,
    RED_CUT,
    SYNCED,
    ArmState,
    StateEncoder,
    encode_json,
)

_STATUS_CODE = {n: k for k, n in enumerate(STATUS_NAMES)}


class StatePublisher:
    """Watcher: publish the loop's state through ``master`` (a ZenohMaster's session)."""

    def __init__(self, master: Any, every: int = 1, info_period: float = 1.0) -> None:
        import zenoh

        self.master = master
        self.every = max(1, int(every))
        self.info_period = info_period
        link = master.link
        s = master.session
        opts = {"congestion_control": zenoh.CongestionControl.DROP,
                "priority": zenoh.Priority.INTERACTIVE_HIGH}
        self._pub = s.declare_publisher(link.key("arm/state"), express=True, **opts)
        self._info_pub = s.declare_publisher(link.key("arm/info"), **opts)
        self._end_pub = s.declare_publisher(link.key("arm/end"))
        self._enc: StateEncoder | None = None
        self._state: ArmState | None = None
        self._info: bytes = b""
        self._next_info = 0.0
        self.seq = 0
        self._task_key: tuple[int, int, int] | None = None

    def _build(self, loop: Any) -> None:
        p = loop.p
        names = p.guard.verdict.rule_names
        stations = p.task.scene.stations if p.task is not None else []
        self._enc = StateEncoder(loop.nv, len(names), len(stations))
        self._state = ArmState(0, 0.0, 0.0, 0, 0, 0, 0, -1, math.nan, math.nan, math.nan,
                               math.nan, math.nan, 0, 0, 0, 0, q_meas=loop.q_meas,
                               q_sent=loop.q_sent, tip=loop.tip, force=loop.force,
                               margins=np.full(len(names), math.nan),
                               progress=bytes(len(stations)), black_cut=bytes(len(stations)))
        self._info = encode_json({
            "joint_names": list(p.model.joint_names), "rule_names": list(names),
            "status_names": list(STATUS_NAMES), "stations": [st.name for st in stations],
            "hold_timeout_s": self.master.settings.hold_timeout,
            "halt_timeout_s": self.master.settings.halt_timeout,
            "rate_hz": p.settings.rate_hz})

    def __call__(self, loop: Any) -> None:
        if loop.cycles % self.every:
            return
        if self._enc is None:
            self._build(loop)
        enc, st, m = self._enc, self._state, self.master
        assert enc is not None and st is not None
        p = loop.p
        echo = m.echo()
        st.seq = self.seq
        st.loop_t = loop.t
        st.cycles = loop.cycles
        st.status = _STATUS_CODE.get(loop.status, 0)
        st.flags = ((ENGAGED if loop.engaged else 0) | (HOLDING if m.holding else 0)
                    | (SYNCED if m.sync.synced else 0))
        st.link = m.link_state
        st.echo_seq, st.echo_t_send, st.echo_t_recv = echo
        st.delay = m.delays.last
        st.jitter = m.delays.jitter
        st.offset = m.sync.offset
        mon = p.monitor
        st.unsafe_commands = int(mon.unsafe_commands) if mon is not None else 0
        st.holds, st.dropped, st.refused = m.holds, m.dropped, m.refused
        verdict = p.guard.verdict
        if loop.status != "released" and len(st.margins):
            st.margins[:] = verdict.margins
        else:
            st.margins[:] = math.nan
        if p.task is not None and enc.ns:
            # rebuilt only when the task changed (a cut, a station lost or fallen)
            key = (len(p.task.events), int(p.task.standing.sum()), p.task.stations_lost)
            if key != self._task_key:
                self._task_key = key
                st.progress = _progress(p.task)
                st.black_cut = bytes(sum(1 << i for i in pr.black_cut if i < 8)
                                     for pr in p.task.progress)
        t3 = p.clock.now()
        st.t_send = t3
        self._pub.put(enc.encode(st))
        m.state_sent(self.seq, echo, t3)
        self.seq += 1
        now = time.monotonic()
        if now >= self._next_info:
            self._next_info = now + self.info_period
            self._info_pub.put(self._info)

    def finish(self, summary: dict[str, Any]) -> None:
        """Put the end of the session (three times: the last messages may be lost)."""
        keep = ("end", "halt", "cycles", "duration_s", "wires_cut", "wrong_wires_cut",
                "stations_lost", "unsafe_commands", "commands_judged_by_monitor")
        msg = encode_json({k: summary.get(k) for k in keep} | {"net": self.master.stats()})
        for _ in range(3):
            self._end_pub.put(msg)
            time.sleep(0.02)


def _progress(task: Any) -> bytes:
    out = bytearray(len(task.progress))
    for k, pr in enumerate(task.progress):
        b = RED_CUT if pr.red_cut else 0
        if pr.lost == "knocked":
            b |= KNOCKED
        elif pr.lost == "forfeited":
            b |= FORFEITED
        if not task.standing[k]:
            b |= FALLEN
        out[k] = b
    return bytes(out)
