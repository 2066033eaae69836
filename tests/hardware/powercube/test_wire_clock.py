"""Every reply deadline and retry window of the driver is measured on the wire's clock.

A tiny bus with its own clock (``wire_time``, a counter): ``recv(timeout)`` with nothing due
advances it by ``timeout`` and returns None, a reply is due ``LATENCY`` after its request, as
on a lockstep simulated bus. Were any deadline read from ``time.monotonic``, the fake clock
would not end exactly at the timeout (and a missing reply would cost real seconds).
"""

from __future__ import annotations

import struct
import time
from collections.abc import Callable, Iterator

import can
import numpy as np
import pytest

from hardware.powercube import protocol as p
from hardware.powercube.cyclic import CyclicStep
from hardware.powercube.driver import DriverOptions, PowerCube
from hardware.powercube.errors import LateReply, ReplyTimeout
from hardware.powercube.options import DriverStats
from hardware.powercube.transport import Transport

T0 = 100.0
LATENCY = 0.25  # binary fractions: the clock's sums are exact
#: what the probe reads from a module of the fake bus: a rotary module at 0, ±1 rad
PARAMS = {
    p.Param.DEF_VERSION: 0x3000, p.Param.DEF_SERIALNO: 7, p.Param.DEF_CONFIG: 0,
    p.Param.ACT_CONFIG: 0, p.Param.ACT_STATE: int(p.State.HOME), p.Param.ACT_FPOS: 0.0,
    **dict.fromkeys((p.Param.ACT_FMINPOS, p.Param.DEF_MINPOS), -1.0),
    **dict.fromkeys((p.Param.ACT_FMAXPOS, p.Param.ACT_FMAXVEL, p.Param.ACT_FMAXACC,
                     p.Param.DEF_MAXPOS, p.Param.DEF_MAXVEL, p.Param.DEF_MAXACC), 1.0),
}


class CounterBus(can.BusABC):
    """Modules that answer GETs from :data:`PARAMS` and extended steps with their ACK,
    ``LATENCY`` after the request, unless ``drop(msg)`` says the reply is lost. ``sent``
    records ``(wire time, id, data)`` of every frame the driver sent."""

    def __init__(self, drop: Callable[[can.Message], bool] = lambda msg: False) -> None:
        self.t = T0
        self.drop = drop
        self.sent: list[tuple[float, int, bytes]] = []
        self.due: list[tuple[float, can.Message]] = []
        super().__init__(channel="counter")

    def wire_time(self) -> float:
        return self.t

    def send(self, msg: can.Message, timeout: float | None = None) -> None:
        data = bytes(msg.data)
        self.sent.append((self.t, msg.arbitration_id, data))
        reply = None
        if msg.arbitration_id & 0x7E0 == p.ID_GET and data[0] == p.Cmd.GET_PARAM:
            value = PARAMS.get(data[1], 0)
            reply = data[:2] + struct.pack("<" + p.PARAM_TYPES[data[1]], value)
        elif data[:2] == bytes((p.Cmd.SET_MOVE, p.Motion.FSTEP_EXT)):
            reply = data[:2] + struct.pack("<fBB", struct.unpack_from("<f", data, 2)[0], 0, 0)
        if reply is not None and not self.drop(msg):
            module = msg.arbitration_id & 0x1F
            self.due.append((self.t + LATENCY, can.Message(
                arbitration_id=p.ID_ACK + module, data=reply, is_extended_id=False)))

    def recv(self, timeout: float | None = None) -> can.Message | None:
        assert timeout is not None, "the driver never blocks without a timeout"
        end = self.t + timeout
        if self.due and self.due[0][0] <= end:
            due, msg = self.due.pop(0)
            self.t = max(self.t, due)
            return msg
        self.t = end
        return None

    def sent_at(self, data: bytes) -> list[float]:
        """Wire times at which ``data`` was sent (to any id)."""
        return [t for t, _, d in self.sent if d == data]

    def sent_to(self, arbitration_id: int, prefix: bytes) -> list[float]:
        """Wire times at which a frame starting with ``prefix`` was sent on the id."""
        return [t for t, arb, d in self.sent if arb == arbitration_id and d.startswith(prefix)]


@pytest.fixture
def make_bus() -> Iterator[Callable[..., CounterBus]]:
    buses: list[CounterBus] = []

    def make(**kwargs: object) -> CounterBus:
        buses.append(CounterBus(**kwargs))  # type: ignore[arg-type]
        return buses[-1]

    yield make
    for bus in buses:
        bus.shutdown()


GET_STATE = p.encode_get_param(1, p.Param.ACT_STATE)
GET_VERSION = p.encode_get_param(1, p.Param.DEF_VERSION)
HALT = p.encode_broadcast(p.Cmd.HALT, 2)[1]


def test_the_transport_takes_the_bus_wire_time_unless_given_a_clock(make_bus) -> None:
    bus = make_bus()
    stats = DriverStats()
    assert Transport(bus, [1], DriverOptions(), stats).now == bus.wire_time

    def clock() -> float:
        return 5.0

    assert Transport(bus, [1], DriverOptions(), stats, now=clock).now is clock
    virtual = can.Bus(interface="virtual", channel="pytest-wire-clock")
    try:
        assert Transport(virtual, [1], DriverOptions(), stats).now is time.monotonic
    finally:
        virtual.shutdown()


def test_a_missing_reply_times_out_after_exactly_the_timeout_of_the_wire_clock(
        make_bus) -> None:
    bus = make_bus(drop=lambda msg: True)
    tr = Transport(bus, [1], DriverOptions(timeout=20.0, retries=0), DriverStats())
    start = time.monotonic()
    with pytest.raises(ReplyTimeout, match="within 20000 ms"):
        tr.exchange([(1, GET_STATE)])
    assert time.monotonic() - start < 10.0  # 20 s of wire time, not of real time
    assert bus.t == T0 + 20.0
    assert bus.sent_at(GET_STATE[1]) == [T0] and bus.sent_at(HALT) == [T0 + 20.0]


def test_the_resynchronising_retry_waits_on_the_wire_clock(make_bus) -> None:
    bus = make_bus(drop=lambda msg: True)
    tr = Transport(bus, [1], DriverOptions(timeout=3.0), DriverStats())
    with pytest.raises(ReplyTimeout, match="nor the resynchronising GET"):
        tr.exchange([(1, GET_STATE)])
    # the marker (GET DEF_VERSION, since the request reads the state) one timeout later,
    # the failure one more timeout later
    assert bus.sent_at(GET_STATE[1]) == [T0]
    assert bus.sent_at(GET_VERSION[1]) == [T0 + 3.0]
    assert bus.sent_at(HALT) == [T0 + 6.0]


@pytest.mark.parametrize(("gap", "second_retry_is_a_fault"), [(7.0, True), (11.0, False)])
def test_the_retry_window_is_measured_on_the_wire_clock(make_bus, gap: float,
                                                        second_retry_is_a_fault: bool) -> None:
    lost = {"left": 1}

    def drop(msg: can.Message) -> bool:
        """Lose one reply to each GET ACT_STATE sent while ``lost["left"]`` is set."""
        if bytes(msg.data) == GET_STATE[1] and lost["left"]:
            lost["left"] -= 1
            return True
        return False

    bus = make_bus(drop=drop)
    stats = DriverStats()
    tr = Transport(bus, [1], DriverOptions(timeout=0.5, retry_window=10.0), stats)
    assert tr.exchange([(1, GET_STATE)]) == [GET_STATE[1] + struct.pack("<I", p.State.HOME)]
    assert stats.retries == 1 and tr.halted is None
    first_retry = T0 + 0.5
    assert bus.sent_at(GET_VERSION[1]) == [first_retry]
    bus.t += gap  # wire time passes, real time hardly does: the next retry comes 1 s + gap
    # after the first
    lost["left"] = 1
    if second_retry_is_a_fault:
        with pytest.raises(LateReply, match="needed a second retry of GET ACT_STATE"):
            tr.exchange([(1, GET_STATE)])
        assert tr.halted is not None
    else:
        tr.exchange([(1, GET_STATE)])
        assert stats.retries == 2 and tr.halted is None


def test_the_cyclic_command_waits_for_its_acks_on_the_wire_clock(make_bus) -> None:
    step = bytes((p.Cmd.SET_MOVE, p.Motion.FSTEP_EXT))
    bus = make_bus(drop=lambda msg: msg.arbitration_id == p.ID_PUT + 2
                   and bytes(msg.data[:2]) == step)
    cube = PowerCube(bus, [1, 2], options=DriverOptions(timeout=5.0))
    assert cube.transport.now == bus.wire_time  # the driver passes nothing: the bus's clock
    cyc = CyclicStep(cube, [1, 2], horizon=0.01, max_dt=0.05)
    cyc.prime()
    t_step = bus.t
    with pytest.raises(ReplyTimeout, match="module 2 did not answer MOVE FSTEP_EXT"):
        cyc.send(np.zeros(2), 0.01)
    # joint 1's ACK comes after LATENCY; joint 2's marker exactly one timeout after the
    # steps, its resent step when the marker's reply is in, the failure one timeout later
    assert bus.sent_to(p.ID_PUT + 1, step) == [t_step]
    assert bus.sent_to(p.ID_GET + 2, bytes((p.Cmd.GET_PARAM, p.Param.ACT_STATE)))[-1] == (
        t_step + 5.0)
    assert bus.sent_to(p.ID_PUT + 2, step) == [t_step, t_step + 5.0 + LATENCY]
    assert bus.sent_at(HALT) == [t_step + 10.0 + LATENCY]
    assert cube.halted is not None
