"""The network master's decisions (hold, halt, re-arm, drops), on a clock the test sets and
a stand-in for the Zenoh session (the samples are handed in as the subscriber would)."""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Any

import numpy as np
import pytest

from hardware.masters import HOME
from modelctl.clock import SimClock
from modelctl.loop.halt import Halt
from modelctl.net.link import Endpoint, LinkOptions
from modelctl.net.master import ZenohMaster
from modelctl.net.messages import encode_reading
from modelctl.net.settings import NetSettings
from modelctl.seams import CUT, DEADMAN


@dataclass
class _Payload:
    data: bytes

    def to_bytes(self) -> bytes:
        return self.data


@dataclass
class _Sample:
    payload: _Payload
    key_expr: str = "modelctl/master"


class _Session:
    def declare_subscriber(self, key: str, cb: Any) -> Any:
        self.cb = cb
        return self

    def undeclare(self) -> None:
        pass


OFFSET = 5.0          # the operator's clock is 5 s behind the arm's
DELAY = 0.01          # one-way, both directions


class _Operator:
    """Sends readings stamped on its own clock (arm − OFFSET) and echoes the states."""

    def __init__(self, m: ZenohMaster, clock: SimClock) -> None:
        self.m, self.clock, self.seq = m, clock, 0
        self.echo_seq, self.echo_t = -1, math.nan
        self.joints = np.array(HOME)

    def send(self, buttons: int, seq: int | None = None, age: float = DELAY) -> None:
        t_op = self.clock.now() - OFFSET - age
        s = self.seq if seq is None else seq
        self.seq = max(self.seq, s) + 1
        self.m._on_sample(_Sample(_Payload(encode_reading(
            s, t_op, self.joints, buttons, self.echo_seq, self.echo_t))))

    def exchange(self) -> None:
        """The arm sends a state now; it arrives DELAY later (operator clock)."""
        echo = self.m.echo()
        k = getattr(self, "_state_seq", 0)
        self._state_seq = k + 1
        self.m.state_sent(k, echo, self.clock.now())
        self.echo_seq, self.echo_t = k, self.clock.now() - OFFSET + DELAY


def _master(**kw: Any) -> tuple[ZenohMaster, _Operator, SimClock]:
    clock = SimClock(100.0)
    link = LinkOptions(Endpoint("tcp", "127.0.0.1", 7447), listen=True)
    m = ZenohMaster(clock, link, NetSettings(**kw), session=_Session())
    return m, _Operator(m, clock), clock


def _synced(m: ZenohMaster, op: _Operator, clock: SimClock) -> None:
    op.send(DEADMAN)
    op.exchange()
    clock.sleep(0.002)
    op.send(DEADMAN)          # echoes the state: the first clock exchange
    assert m.sync.synced


def test_holds_until_the_clock_is_known_then_follows() -> None:
    m, op, clock = _master()
    assert m.read().buttons == 0 and m.holding            # nothing yet: hold
    op.send(DEADMAN | CUT)
    assert m.read().buttons == 0                          # no offset yet: hold
    _synced(m, op, clock)
    assert m.sync.offset == pytest.approx(OFFSET, abs=1e-9)
    ms = m.read()
    assert ms.buttons == DEADMAN and not m.holding and ms.time == clock.now()
    assert m.delays.last == pytest.approx(DELAY, abs=1e-9)


def test_old_reading_holds_and_silence_halts() -> None:
    m, op, clock = _master(hold_timeout=0.1, halt_timeout=0.5)
    _synced(m, op, clock)
    assert m.read().buttons == DEADMAN and m.holds == 0
    op.send(DEADMAN, age=0.15)                            # delivered 150 ms late
    assert m.read().buttons == 0 and m.holding and m.holds == 1
    op.send(DEADMAN)
    assert m.read().buttons == DEADMAN                    # fresh again: edge re-arm
    clock.sleep(0.2)
    assert m.read().buttons == 0                          # none new for 0.2 s: hold
    clock.sleep(0.31)
    with pytest.raises(Halt) as e:
        m.read()
    assert e.value.cause == "link_down" and m.stats()["link"] == "down"


def test_release_policy_needs_a_new_press() -> None:
    m, op, clock = _master(rearm="release")
    _synced(m, op, clock)
    assert m.read().buttons == 0                          # connected holding the deadman
    op.send(0)
    assert m.read().buttons == 0
    op.send(DEADMAN | CUT)
    assert m.read().buttons == DEADMAN | CUT              # released, pressed: follows


def test_old_duplicated_and_reordered_readings_are_dropped() -> None:
    m, op, clock = _master()
    _synced(m, op, clock)
    op.joints = np.array(HOME) + 0.1
    op.send(DEADMAN, seq=10)
    op.joints = np.array(HOME) + 0.2
    op.send(DEADMAN, seq=9)                               # overtaken: dropped
    op.send(DEADMAN, seq=10)                              # duplicate: dropped
    assert m.dropped == 2
    assert m.read().joints == pytest.approx(np.array(HOME) + 0.1)


def test_no_operator_halts_after_the_connect_timeout() -> None:
    m, _, clock = _master(connect_timeout=2.0)
    clock.sleep(1.9)
    assert m.read().buttons == 0
    clock.sleep(0.2)
    with pytest.raises(Halt, match="no reading from the operator"):
        m.read()


def test_operator_done_only_ends() -> None:
    m, op, clock = _master()
    _synced(m, op, clock)
    assert not m.done
    m._on_sample(_Sample(_Payload(encode_reading(op.seq, clock.now() - OFFSET - DELAY,
                                                 op.joints, 0, op.echo_seq, op.echo_t,
                                                 flags=1))))
    assert m.done and m.read().buttons == 0
