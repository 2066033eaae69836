"""The loopcan wire: delivery to every other handle, bit time, arbitration, overruns."""

from __future__ import annotations

import itertools
import os
import select
import time

import can
import pytest

from hardware.loopcan import LoopCanBus, Wire
from hardware.loopcan.wire import frame_bits
from hardware.powercube.budget import frame_bits_exact

_count = itertools.count()


@pytest.fixture
def channel() -> str:
    return f"pytest-loopcan-{os.getpid()}-{next(_count)}"


@pytest.fixture
def wire(channel: str):
    w = Wire(channel, 1_000_000).start()
    yield w
    w.close()


def _msg(arb: int, data: bytes) -> can.Message:
    return can.Message(arbitration_id=arb, data=data, is_extended_id=False)


def test_the_entry_point_opens_a_handle(wire: Wire, channel: str) -> None:
    bus = can.Bus(interface="loopcan", channel=channel)
    try:
        assert isinstance(bus, LoopCanBus)
    finally:
        bus.shutdown()


def test_every_other_handle_gets_the_frame_and_the_sender_does_not(wire: Wire,
                                                                     channel: str) -> None:
    a, b, c = (LoopCanBus(channel) for _ in range(3))
    try:
        a.send(_msg(0x123, b"\x01\x02\x03"))
        for h in (b, c):
            m = h.recv(1.0)
            assert m is not None
            assert (m.arbitration_id, bytes(m.data), m.is_extended_id) == (0x123, b"\x01\x02\x03",
                                                                          False)
            assert abs(m.timestamp - time.time()) < 1.0  # python-can's clock
        assert a.recv(0.05) is None
    finally:
        for h in (a, b, c):
            h.shutdown()


def test_frames_take_their_bit_time_back_to_back(channel: str) -> None:
    """Frames waiting together leave one right after the other, each after its bit time."""
    wire = Wire(channel, 1_000_000)
    a, b = LoopCanBus(channel), LoopCanBus(channel)
    try:
        wire._accept()
        frames = [_msg(0x0E1 + k, bytes([0x0B, 0x10, k, 0, 0, 0, 0x14, 0])) for k in range(5)]
        for f in frames:
            a.send(f)
        time.sleep(0.05)
        wire.start()                   # all five wait when the wire starts
        got = [b.recv(1.0) for _ in frames]
        assert all(m is not None for m in got)
        assert [m.arbitration_id for m in got] == [f.arbitration_id for f in frames]  # type: ignore[union-attr]
        stamps = [m.timestamp for m in got]  # type: ignore[union-attr]
        # after the first, each frame ends exactly its own bit time after the one before
        for k in range(1, 5):
            bits = frame_bits_exact(frames[k].arbitration_id, bytes(frames[k].data))
            assert stamps[k] - stamps[k - 1] == pytest.approx(bits / 1e6, abs=2e-6)
    finally:
        a.shutdown()
        b.shutdown()
        wire.close()


def test_the_lowest_identifier_wins_arbitration(channel: str) -> None:
    """Frames waiting together go out by priority (lower id first), ties by arrival."""
    wire = Wire(channel, 125_000)
    a, b = LoopCanBus(channel), LoopCanBus(channel)
    try:
        wire._accept()
        for k, arb in enumerate((0x300, 0x100, 0x200, 0x100)):
            a.send(_msg(arb, bytes([k])))
        time.sleep(0.05)
        # the wire takes them all at once: they contend together
        wire.start()
        got = [b.recv(1.0) for _ in range(4)]
        order = [(m.arbitration_id, m.data[0]) for m in got]  # type: ignore[union-attr]
        assert order == [(0x100, 1), (0x100, 3), (0x200, 2), (0x300, 0)]
    finally:
        a.shutdown()
        b.shutdown()
        wire.close()


def test_a_handle_that_does_not_read_cannot_stall_the_wire(wire: Wire, channel: str) -> None:
    sender, reader, sleeper = (LoopCanBus(channel) for _ in range(3))
    try:
        n = 3000
        for k in range(n):
            sender.send(_msg(0x010, k.to_bytes(2, "little")))
            if k % 50 == 49:
                while reader.recv(0.0) is not None:
                    pass
        deadline = time.monotonic() + 5.0
        while wire.frames < n and time.monotonic() < deadline:
            time.sleep(0.01)
        assert wire.frames == n          # everything went over the wire
        assert wire.overruns > 0         # the sleeper's buffer filled and lost frames
    finally:
        for h in (sender, reader, sleeper):
            h.shutdown()


def test_a_wire_that_goes_away_is_an_error(channel: str) -> None:
    wire = Wire(channel).start()
    bus = LoopCanBus(channel)
    wire.close()
    with pytest.raises(can.CanOperationError, match=r"closed|failed"):
        for _ in range(3):
            bus.recv(0.5)
    bus.shutdown()


def test_no_wire_and_bad_names_are_one_line_errors(channel: str) -> None:
    with pytest.raises(can.CanInitializationError, match="no wire answers"):
        LoopCanBus(channel)
    with pytest.raises(can.CanInitializationError, match="letters, digits"):
        LoopCanBus("bad name with spaces")


def test_a_channel_is_served_by_one_wire(wire: Wire, channel: str) -> None:
    with pytest.raises(OSError, match="taken"):
        Wire(channel)


def test_frame_lengths() -> None:
    assert frame_bits(0x0E1, bytes(8), 0) == frame_bits_exact(0x0E1, bytes(8))
    assert frame_bits(0x004, bytes(8), 4) < frame_bits(0x0E1, bytes(8), 0)  # error frame
    assert frame_bits(0x1ABCDEF, bytes(8), 1) > frame_bits(0x0E1, bytes(8), 0)  # extended


def test_an_external_simulated_arm_on_loopcan_drives_like_a_real_one(channel: str) -> None:
    """``modelctl sim-arm --interface loopcan`` in another process, and the driver on the
    init string ``LOOPCAN:<channel>,1000``: a session's arm, with no simulator in sight."""
    import subprocess
    import sys

    from hardware.powercube import PowerCubeArm
    from hardware.powercube.arm import ArmConfig

    proc = subprocess.Popen([sys.executable, "-m", "modelctl", "sim-arm", "--interface",
                             "loopcan", "--channel", channel, "--duration", "20"],
                            stdout=subprocess.PIPE, text=True)
    try:
        assert proc.stdout is not None
        assert f"LOOPCAN:{channel},1000" in proc.stdout.readline()
        arm = PowerCubeArm(ArmConfig(init=f"LOOPCAN:{channel},1000"))
        arm.start()
        try:
            q = arm.read().q.copy()
            for _ in range(20):
                q[0] += 0.004
                state = arm.send(q, 0.01)
                time.sleep(0.01)
            assert state.q[0] > 0.02     # it moved, one buffered step behind
        finally:
            arm.close()
    finally:
        proc.terminate()
        proc.wait(5)


class _Echo:
    """A local node that answers each frame of id 0x0E1 with id 0x0A1, ``delay`` s after
    the frame ended (as a simulated module does)."""

    def __init__(self, delay: float) -> None:
        self.delay = delay
        self.due: list[tuple[float, bytes]] = []

    def on_frame(self, arbitration_id: int, data: bytes, flags: int, t: float) -> None:
        if arbitration_id == 0x0E1:
            self.due.append((t + self.delay, bytes(data)))

    def next_due(self) -> float:
        return self.due[0][0] if self.due else float("inf")

    def pop_due(self, t: float) -> tuple[int, bytes, int] | None:
        if self.due and self.due[0][0] <= t:
            return 0x0A1, self.due.pop(0)[1], 0
        return None


def _exchange(channel: str, lookahead: float) -> tuple[list[float], list[float], float]:
    """Five requests to the echo node: the stamps of the replies (4 ms after their
    requests) relative to the first request's end, how late after its stamp ``recv``
    handed each over, and how early the first reply could be read from the socket (s
    before its stamp; <= 0: not early)."""
    wire = Wire(channel, 1_000_000, nodes=[_Echo(0.004)], lookahead=lookahead)
    sender, listener = LoopCanBus(channel), LoopCanBus(channel)
    try:
        wire._accept()
        for k in range(5):
            sender.send(_msg(0x0E1, bytes([k, 0, 0, 0, 0, 0, 0, 0])))
        time.sleep(0.05)
        wire.start()                       # the five requests wait together
        first = listener.recv(1.0)         # the first request, as a listener sees it
        assert first is not None and first.arbitration_id == 0x0E1
        # the sender hears the replies too: read the first straight from its socket
        select.select((sender._sock,), (), (), 1.0)
        raw = sender._receive(1.0)
        assert raw is not None
        early = raw.timestamp - time.time()
        replies, lag = [], []
        for _ in range(5):
            m = listener.recv(1.0)
            while m is not None and m.arbitration_id != 0x0A1:
                m = listener.recv(1.0)
            assert m is not None
            lag.append(time.time() - m.timestamp)
            replies.append(m.timestamp - first.timestamp)
        return replies, lag, early
    finally:
        sender.shutdown()
        listener.shutdown()
        wire.close()


def test_a_lookahead_keeps_the_schedule_and_hands_frames_over_at_their_stamps() -> None:
    """With a lookahead the wire delivers a reply before its transmission has ended (the
    first reply can be read from the socket early), the stamps are those of the wire
    without a lookahead (bit times and reply delays exact), and ``recv`` never hands a
    frame over before its stamp."""
    strict, strict_lag, strict_early = _exchange(f"pytest-loopcan-{os.getpid()}-la0", 0.0)
    ahead, ahead_lag, ahead_early = _exchange(f"pytest-loopcan-{os.getpid()}-la1", 0.009)
    assert ahead == pytest.approx(strict, abs=2e-6)
    assert strict_early <= 0.0 < ahead_early     # only the lookahead delivers early
    assert min(ahead_lag) >= -1e-4               # never handed over before its stamp
    assert min(strict_lag) >= -1e-4


def test_a_lookahead_is_bounded() -> None:
    for bad in (-0.001, 0.02, float("nan")):
        with pytest.raises(ValueError, match="lookahead"):
            Wire(f"pytest-loopcan-{os.getpid()}-bad", lookahead=bad)
