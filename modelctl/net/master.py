"""``ZenohMaster``: the master of the arm's station is the network (the Master seam).

The operator's station (:mod:`.publisher`) publishes readings; this class subscribes to
them and hands the loop the newest valid one. Nothing that arrives is trusted:

- a message that does not decode (wrong size, version, a NaN, a button mask out of range)
  is refused and counted (``refused``), logged once a second at most;
- a reading whose sequence number is not above the newest one taken is dropped (old,
  duplicated or reordered: ``dropped``);
- the age of a reading is estimated on the arm's clock, ``now − (t_send + θ)`` with θ the
  clock offset of :mod:`.clock_sync` (estimated, never assumed zero; until it is known the
  arm holds);
- older than ``hold_timeout`` (or no new reading for that long): the arm **holds**, the
  reading is reported with the deadman (and cut) released;
- no valid reading for ``halt_timeout``: :meth:`read` raises ``Halt("link_down", …)``;
- after a hold the loop re-engages only through the deadman (``rearm``, see
  :mod:`.settings`).

:meth:`read` never blocks: the subscriber's callback (a Zenoh thread) replaces one tuple,
``read`` takes it; neither waits for the other. The readings it returns are stamped with
the loop clock's *now*: the age check is this class's (the loop's 20 ms ``stale_timeout``
is for a master beside the arm, see :mod:`.settings`).
"""

from __future__ import annotations

import contextlib
import math
import sys
import time
from typing import Any

import numpy as np

from hardware.masters.omni_ranges import HOME
from hardware.priority import ThreadPriority
from modelctl.loop.halt import Halt
from modelctl.net.clock_sync import ClockSync, DelayStats
from modelctl.net.link import LinkOptions, open_session
from modelctl.net.messages import LINK_STATES, OPERATOR_DONE, MessageError, decode_reading
from modelctl.net.settings import NetSettings
from modelctl.seams import CUT, DEADMAN, MasterState

#: states whose send times are kept to pair with the operator's echo (clock sync)
_ECHO_RING = 256


class ZenohMaster:
    """The network as the master. ``clock``: the loop's clock (a real one: the two stations
    run in real time); ``link``: how to open the session; ``settings``: the timeouts."""

    n_joints = 6

    def __init__(self, clock: Any, link: LinkOptions, settings: NetSettings | None = None,
                 *, session: Any = None) -> None:
        self.clock = clock
        self.link = link
        self.settings = settings or NetSettings()
        self.sync = ClockSync()
        self.delays = DelayStats()
        self.received = 0
        self.accepted = 0
        self.dropped = 0
        self.refused = 0
        self.holds = 0
        self.hold_s = 0.0
        self.link_state = LINK_STATES.index("waiting")
        self._latest: tuple[int, float, float, np.ndarray, int] | None = None
        self._last_seq = -1
        self._ring: list[tuple[int, int, float, float, float] | None] = [None] * _ECHO_RING
        self._refused_log = 0.0
        self._out = MasterState(0.0, np.array(HOME, dtype=float), 0)
        self._joints = np.array(HOME, dtype=float)
        self._holding = True
        self._hold_since: float | None = None
        self._need_release = False
        self._t_open = clock.now()
        self._operator_done = False
        #: the newest reading the loop used: its seq and send time (operator clock)
        self.used_seq = -1
        self.used_t_send = math.nan
        self.used_t_recv = math.nan
        #: raises the priority of Zenoh's callback threads to the loop's (the session sets
        #: its policy on the real clock: they take the interpreter lock the loop needs)
        self.callback_priority = ThreadPriority("loop", None)
        self._own_session = session is None
        self.session = session if session is not None else open_session(link)
        self._sub = self.session.declare_subscriber(link.key("master"), self._on_sample)

    # -- the force channel: the force travels in the arm's state to the operator's station
    # (the state publisher sends the loop's force); that station's device layer renders it
    # under its own stale timeout, for the link's delay is not the loop's
    def render_force(self, force: np.ndarray, t: float) -> None:
        """Nothing to do here: the state publisher sends the loop's force every cycle."""

    def force_off(self, reason: str) -> None:
        """Nothing to do here: the loop's force is zero after a halt, and the operator's
        station zeroes it when states stop coming."""

    # -- the subscriber (a Zenoh thread) -------------------------------------------------
    def _on_sample(self, sample: Any) -> None:
        self.callback_priority()
        t2 = self.clock.now()
        self.received += 1
        try:
            r = decode_reading(sample.payload.to_bytes())
        except MessageError as exc:
            self.refused += 1
            now = time.monotonic()
            if now >= self._refused_log:
                self._refused_log = now + 1.0
                print(f"modelctl net: refused a message on {sample.key_expr}: {exc} "
                      f"({self.refused} refused so far)", file=sys.stderr)
            return
        if r.seq <= self._last_seq:
            self.dropped += 1
            return
        self._last_seq = r.seq
        self.delays.arrival(r.t_send, t2)
        if r.echo_seq >= 0:
            e = self._ring[r.echo_seq % _ECHO_RING]
            if e is not None and e[0] == r.echo_seq:
                _, _, t1, t2e, t3 = e
                self.sync.add(t1, t2e, t3, r.echo_t_recv)
        if self.sync.synced:
            self.delays.delay(t2 - (r.t_send + self.sync.offset))
        self.accepted += 1
        self._operator_done = bool(r.flags & OPERATOR_DONE)
        self._latest = (r.seq, r.t_send, t2, r.joints, r.buttons)

    # -- the state publisher's side of the clock exchange --------------------------------
    def echo(self) -> tuple[int, float, float]:
        """The reading to echo in the next state: (seq, its t_send, its arrival)."""
        latest = self._latest
        if latest is None:
            return -1, math.nan, math.nan
        return latest[0], latest[1], latest[2]

    def state_sent(self, state_seq: int, echo: tuple[int, float, float], t3: float) -> None:
        """The arm's side sent state ``state_seq`` at ``t3`` echoing ``echo``."""
        if echo[0] >= 0:
            self._ring[state_seq % _ECHO_RING] = (state_seq, echo[0], echo[1], echo[2], t3)

    # -- the Master seam -----------------------------------------------------------------
    def read(self) -> MasterState:
        now = self.clock.now()
        s = self.settings
        out = self._out
        out.time = now
        latest = self._latest
        if latest is None:
            if now - self._t_open > s.connect_timeout:
                raise Halt("link_down", f"no reading from the operator's station within "
                           f"{s.connect_timeout:g} s on {self.link.endpoint.text}")
            return self._hold(now, "waiting")
        seq, t_send, t_recv, joints, buttons = latest
        since = now - t_recv
        if since > s.halt_timeout:
            self.link_state = LINK_STATES.index("down")
            raise Halt("link_down", f"no valid reading from the operator for {since:.2f} s "
                       f"(limit {s.halt_timeout:g} s): the link is down")
        age = now - (t_send + self.sync.offset) if self.sync.synced else math.inf
        if since > s.hold_timeout or not age <= s.hold_timeout:
            out.joints[:] = joints
            return self._hold(now, "stale")
        # fresh
        self.used_seq, self.used_t_send, self.used_t_recv = seq, t_send, t_recv
        if self._holding:
            self._holding = False
            if self._hold_since is not None:
                self.hold_s += now - self._hold_since
            self._need_release = s.rearm == "release" and bool(buttons & DEADMAN)
        if self._need_release and not buttons & DEADMAN:
            self._need_release = False
        self.link_state = LINK_STATES.index("fresh")
        out.joints[:] = joints
        out.buttons = buttons & ~(DEADMAN | CUT) if self._need_release else buttons
        return out

    def _hold(self, now: float, state: str) -> MasterState:
        if not self._holding:
            self._holding = True
            self._hold_since = now
            self.holds += 1
        self.link_state = LINK_STATES.index(state)
        self._out.buttons = 0
        return self._out

    @property
    def holding(self) -> bool:
        return self._holding

    @property
    def done(self) -> bool:
        """The operator's station says its operator has finished (the loop then ends the
        session as ``operator_done``; a flag that can only end a session, never move)."""
        return self._operator_done

    def stats(self) -> dict[str, Any]:
        """The link's figures (the session's summary ``net``)."""
        hold_s = self.hold_s
        if self._holding and self._hold_since is not None:
            hold_s += self.clock.now() - self._hold_since
        return {
            "endpoint": self.link.endpoint.text,
            "tls": self.link.tls is not None,
            "received": self.received, "accepted": self.accepted, "dropped": self.dropped,
            "refused": self.refused, "holds": self.holds, "hold_s": round(hold_s, 3),
            "link": LINK_STATES[self.link_state],
            "clock_offset_ms": None if not self.sync.synced else
            round(self.sync.offset * 1e3, 3),
            "round_trip_ms": None if not self.sync.synced else
            round(self.sync.round_trip * 1e3, 3),
            "delay": self.delays.summary(),
            "hold_timeout_s": self.settings.hold_timeout,
            "halt_timeout_s": self.settings.halt_timeout,
        }

    def close(self) -> None:
        with contextlib.suppress(Exception):
            self._sub.undeclare()
        if self._own_session:
            with contextlib.suppress(Exception):
                self.session.close()


class NetworkMaster(ZenohMaster):
    """A :class:`ZenohMaster` that also brings its state publisher (the session builder
    adds :meth:`watchers` to the loop and calls :meth:`finish` with the summary)."""

    def __init__(self, clock: Any, link: LinkOptions, settings: NetSettings | None = None,
                 *, session: Any = None) -> None:
        super().__init__(clock, link, settings, session=session)
        from modelctl.net.state import StatePublisher

        self.publisher = StatePublisher(self)

    def watchers(self) -> tuple[Any, ...]:
        return (self.publisher,)

    def finish(self, summary: dict[str, Any]) -> dict[str, Any]:
        self.publisher.finish(summary)
        return {"net": self.stats()}


def master_kind(link: LinkOptions | None, settings: NetSettings | None) -> Any:
    """The ``zenoh`` kind for :func:`hardware.masters.open_master`."""
    from modelctl.errors import InputError

    def make(arg: str | None, *, clock: Any, **options: Any) -> NetworkMaster:
        if arg is not None or options:
            raise InputError("master 'zenoh' takes no argument; give the endpoint with "
                             "--listen ENDPOINT")
        if link is None:
            raise InputError("--master zenoh needs --listen ENDPOINT (e.g. "
                             "tcp/127.0.0.1:7447)")
        return NetworkMaster(clock, link, settings)

    return make
