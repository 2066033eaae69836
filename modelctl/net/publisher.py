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

The station knows whether the arm's side hears it (``connect_timeout``, ``state_timeout``;
the command's defaults and why are in :mod:`.link`). The sign that the arm's station has
accepted this one is its state arriving: Zenoh opens the session and retries the
connection in the background whatever happens, and the list of connected peers is not
empty also when the arm's access control refuses every message of this station. Until the
first state the station looks at its link every 0.1 s:

- the arm's side has a subscriber matching this station's readings (the publisher's
  matching status): it accepted this station and builds its session; wait for its state
  up to ``connect_timeout``;
- connected to a peer that subscribes to nothing of this station (refused by the arm's
  access list, or another key prefix), or refused in the handshake (why: Zenoh's log, see
  :class:`~.link.ZenohLog`), for ``state_timeout``: not connected;
- nothing answers (connection refused, unreachable: the arm's station may still be
  starting): not connected after ``connect_timeout``.

After the first state, none for ``state_timeout`` is a lost link once the arm's side is
gone (no peer, or no subscriber to the readings); while it is still connected and
subscribed (it ends its session: its end comes after the monitor's last report and the
run's files) up to ``connect_timeout``. Either ends :meth:`run` with :attr:`problem`: one
line saying where it connected, what Zenoh reported and what to check.
"""

from __future__ import annotations

import contextlib
import math
import re
import threading
import time
from collections.abc import Callable
from typing import Any

import numpy as np

from modelctl.clock import RealClock
from modelctl.errors import InputError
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

#: how often the station looks at its link while no state arrives, s
_CHECK_PERIOD = 0.1
#: Zenoh's reasons that mean nothing answered (not a refusal): the arm may still be starting
_UNREACHED = re.compile(r"connection refused|timed out|unreachable|no route|resolve|not known|"
                        r"name or service|network is down", re.IGNORECASE)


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
    ``faults``: a fault plan between the stations (tests); ``connect_timeout``,
    ``state_timeout``: how long it goes on without the arm's state (None: for ever; see the
    module's description); ``log``: Zenoh's log (:func:`~.link.zenoh_log`) for the reason
    a connection failed."""

    def __init__(self, master: Any, link: LinkOptions, *, clock: Any = None,
                 task: TaskState | None = None, rate_hz: float = 1000.0,
                 faults: FaultPlan | None = None, session: Any = None,
                 on_state: Callable[[ArmState], None] | None = None,
                 connect_timeout: float | None = None, state_timeout: float | None = None,
                 log: Any = None, render_force: bool = False) -> None:
        import zenoh

        for name, v in (("connect_timeout", connect_timeout), ("state_timeout", state_timeout)):
            if v is not None and not 0 < v < 1e6:
                raise InputError(f"--{name.replace('_', '-')} {v:g} must be a positive number "
                                 "of seconds")
        #: the master's force channel, when the station renders the arm's force
        render = getattr(master, "render_force", None) if render_force else None
        if render_force and render is None:
            raise InputError("--feedback: this station's master has no force output; use "
                             "--master omni or scripted")
        self._render = render
        self.connect_timeout = connect_timeout
        self.state_timeout = state_timeout
        self.log = log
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
        #: the arrival of the newest arm state (this station's clock), None before the first
        self.last_heard: float | None = None
        #: why the station is not connected or lost the link (one line), None if it is not
        self.problem: str | None = None
        self._refusal: str | None = None
        self._refusal_since = 0.0
        self._next_check = -math.inf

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
        if self._render is not None:
            # the arm's force, stamped with its arrival: this station's device layer drops
            # it after its own timeout (the link's delay is not the loop's)
            self._render(st.force, now)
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
            self.last_heard = arrived[-1][0]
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
            lost = self._watch(now, now - t0)
            if lost is not None:
                why = lost
                break
            next_t += period
            if next_t < now - 10 * period:       # far behind: do not catch up in a burst
                next_t = now
            clock.sleep_until(next_t)
        # keep taking the arm's state a little (its end may still be on the way)
        wait = self.end is None and until_end and why not in ("not_connected", "link_lost")
        stop_at = time.monotonic() + (linger if wait else 0.0)
        while self.end is None and time.monotonic() < stop_at:
            time.sleep(0.01)
        watching = self.connect_timeout is not None or self.state_timeout is not None
        if watching and self.problem is None and self.last_heard is None and self.end is None:
            self.problem = self._explain(clock.now() - t0)
        return why

    # -- does the arm's side hear this station? ------------------------------------------
    def _watch(self, now: float, elapsed: float) -> str | None:
        """``"not_connected"`` or ``"link_lost"`` (and :attr:`problem`) when the arm's state
        does not come; None while it does or may still come."""
        st, ct = self.state_timeout, self.connect_timeout
        if self.last_heard is not None:
            gap = now - self.last_heard
            if st is None or gap <= st or now < self._next_check:
                return None
            self._next_check = now + _CHECK_PERIOD
            peers, matched, _ = self._look()
            if peers and matched and (ct is None or gap <= ct):
                return None          # connected, subscribed, quiet: ending its session?
            self.problem = self._explain(elapsed, gap)
            return "link_lost"
        if (st is None and ct is None) or now < self._next_check:
            return None
        self._next_check = now + _CHECK_PERIOD
        peers, matched, reason = self._look()
        refusal = None
        if peers and not matched:
            refusal = "shares nothing"
        elif not peers and reason is not None and not _UNREACHED.search(reason):
            refusal = "handshake"
        if refusal != self._refusal:
            self._refusal, self._refusal_since = refusal, now
        if (refusal is not None and st is not None and now - self._refusal_since >= st) or \
                (ct is not None and elapsed >= ct):
            self.problem = self._explain(elapsed)
            return "not_connected"
        return None

    def _look(self) -> tuple[bool, bool, str | None]:
        """(connected to a peer, the arm's side subscribes to the readings, why Zenoh's last
        connection attempt failed)."""
        try:
            peers = bool(self.session.info.peers_zid())
            matched = bool(self._pub.matching_status.matching)
        except Exception:            # a closed session: nothing is connected
            peers = matched = False
        failure = self.log.failure() if self.log is not None else None
        return peers, matched, None if failure is None else failure[1]

    def _explain(self, elapsed: float, gap: float | None = None) -> str:
        """One line: where, what Zenoh reported or the link shows, what to check."""
        link = self.link
        ep, tls = link.endpoint.text, link.tls
        peers, matched, reason = self._look()
        zen = f" (Zenoh: {reason})" if reason else ""
        if gap is None:
            head = f"not connected: no state from the arm's station at {ep} within {elapsed:.1f} s"
        else:
            head = (f"link lost: no state from the arm's station at {ep} for {gap:.1f} s "
                    f"(after {self.states} states)")
        if gap is not None:
            what = (f"the connection closed{zen}" if not peers else
                    "the arm's side no longer subscribes to this station's readings"
                    if not matched else "the arm's station is connected but stopped sending")
            check = ("whether the arm's station still runs (did its session end or halt?) and "
                     "the network")
        elif not peers and reason is not None and not _UNREACHED.search(reason):
            what = f"the arm's side refused the connection in the handshake{zen}"
            if tls is not None:
                check = (f"that {tls.ca.name} of --tls is the CA that signed the arm's certificate "
                         f"and this station's ({tls.cert.name}), that neither has expired, and "
                         f"that the arm's certificate names {link.endpoint.host}")
            else:
                check = ("whether the arm's station listens with tls (then --connect "
                         "tls/HOST:PORT --tls DIR)")
        elif not peers:
            what = f"nothing answers there{zen or ' (Zenoh reported no reason)'}"
            check = (f"that the arm's station runs (modelctl teleop --master zenoh --listen {ep}),"
                     " the host and the port, and a firewall"
                     + (", and the certificate set (--tls)" if tls is not None and not reason
                        else ""))
        elif not matched:
            key = link.key("master")
            if tls is not None:
                cn = tls.common_name()
                name = repr(cn) if cn else f"of {tls.cert.name}"
                what = (f"the arm's side accepted the TLS connection but shares nothing with this "
                        f"station (no subscriber to {key}, no state): its access control refuses "
                        f"the certificate's common name {name}")
                check = (f"that the arm allows that name (its --operator-cn, 'operator' by "
                         f"default) or use the certificate it allows (--identity), and the same "
                         f"--key ({link.prefix})")
            else:
                what = f"a Zenoh peer answers but has no subscriber to {key} and sends no state"
                check = (f"that it is the arm's station (modelctl teleop --master zenoh) with the "
                         f"same --key ({link.prefix})")
        else:
            what = "the arm's station subscribes to this station's readings but sent no state"
            check = "the arm's station's output (did its session end, halt, or not start?)"
        return f"{head}: {what}; check {check}"

    def stop(self) -> None:
        self._stop.set()

    def summary(self) -> dict[str, Any]:
        st = self.state
        return {"readings_published": self.seq, "states_received": self.states,
                "bad_messages": self.bad_messages, "faults": self.out.counts(),
                "arm_end": self.end, "problem": self.problem,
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
