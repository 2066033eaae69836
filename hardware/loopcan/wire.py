"""``Wire``: a model of one CAN wire that loopcan handles of several processes share.

The wire runs in one thread of one process (the simulated arm's, in a real-time session)
and listens on the channel's Unix socket. Each frame a handle sends waits for the wire;
when the wire is free, the waiting frame with the lowest identifier wins (CAN arbitration;
ties go to the earlier), occupies the wire for its exact bit time at ``bitrate``
(stuffing and CRC computed, :func:`hardware.powercube.budget.frame_bits_exact`, plus the
interframe space) and is delivered, stamped with the moment its transmission ended, to
every handle but its sender and to every local node. Local nodes live in the wire's
process (the simulated modules): they see each frame at its end time and queue their own
frames (replies) for a later time; those frames contend for the wire like any other.

Timing is kept on a nominal schedule (monotonic clock): when the wire's thread wakes up
late it delivers what is overdue with the times it should have had, so its own wake-up
latency delays delivery but never stretches the schedule.

With a ``lookahead`` (s), the wire runs its schedule that far ahead of the clock: a frame
whose transmission will have ended within ``lookahead`` of now is delivered at once, stamped
with its end time, and a handle's ``recv`` holds it until then (:class:`~.bus.LoopCanBus`).
A request and its replies then cost each process one wake-up, not one per frame: a
control cycle's exchange with five modules (ten frames and five reply latencies) would
otherwise chain some fifteen wake-ups of two processes, each of which waits for a core on
a busy machine without real-time priority (``docs/performance.md``, "The wire's
lookahead"). What this costs in fidelity: a frame that reaches the wire less than
``lookahead`` before an arbitration already decided contends at the next one instead (it
is delayed by at most ``lookahead``, never reordered against frames that waited with it);
stamps, bit times and the arbitration among frames that wait together are exact.

A handle that does not read loses frames once its socket buffer is full (counted in
:attr:`Wire.overruns`, as a CAN controller's receive overrun): a stalled process can never
stall the wire.
"""

from __future__ import annotations

import contextlib
import logging
import math
import select
import socket
import threading
import time
from collections.abc import Callable, Sequence
from dataclasses import dataclass, field
from typing import Protocol

from hardware.powercube.budget import frame_bits_exact, frame_bits_worst

from . import frames
from .address import socket_address

log = logging.getLogger(__name__)

#: extra bits of an extended (29-bit) identifier: SRR, IDE and 18 more id bits (stuffed)
_EXTENDED_BITS = 24
#: an error frame: error flag (6) + echo (up to 6) + delimiter (8) + interframe space (3)
_ERROR_FRAME_BITS = 23
#: the longest lookahead a wire accepts, s (a handle holds an early frame at most this long)
MAX_LOOKAHEAD = 0.01


class LocalNode(Protocol):
    """A node simulated inside the wire's process."""

    def on_frame(self, arbitration_id: int, data: bytes, flags: int, t: float) -> None:
        """A frame on the wire, its transmission ended at monotonic time ``t``."""

    def next_due(self) -> float:
        """When the node next has a frame to transmit (monotonic; inf: none)."""

    def pop_due(self, t: float) -> tuple[int, bytes, int] | None:
        """The node's next frame due at or before ``t``: (id, data, flags)."""


@dataclass(order=True)
class _Waiting:
    submitted: float
    seq: int
    arbitration_id: int = field(compare=False)
    data: bytes = field(compare=False)
    flags: int = field(compare=False)
    source: object = field(compare=False)


def frame_bits(arbitration_id: int, data: bytes, flags: int) -> int:
    """Bits this frame occupies the wire for, interframe space included."""
    if flags & frames.ERROR:
        return _ERROR_FRAME_BITS
    if flags & frames.EXTENDED or arbitration_id > 0x7FF:
        return frame_bits_worst(0 if flags & frames.REMOTE else len(data)) + _EXTENDED_BITS
    if flags & frames.REMOTE:
        return frame_bits_worst(0)
    return frame_bits_exact(arbitration_id, data)


class Wire:
    """One CAN wire on the loopcan channel ``channel`` (see the module docstring).

    ``nodes`` run inside this process; ``bitrate`` in bit/s, or None for an ideal wire that
    takes no time (a benchmark's: what a listener can take when frames come faster than any
    bus carries them). :meth:`serve` runs the wire
    in the calling thread until :meth:`stop` (or ``until`` returns True); :meth:`start`
    runs it in a daemon thread.
    """

    def __init__(self, channel: str, bitrate: int | None = 1_000_000, *,
                 nodes: Sequence[LocalNode] = (), backlog: int = 16,
                 lookahead: float = 0.0) -> None:
        if bitrate is not None and not (isinstance(bitrate, int)
                                        and 10_000 <= bitrate <= 1_000_000):
            raise ValueError(f"bit rate {bitrate!r} bit/s: give 10,000 … 1,000,000")
        if not (math.isfinite(lookahead) and 0.0 <= lookahead <= MAX_LOOKAHEAD):
            raise ValueError(f"lookahead {lookahead!r} s: give 0 … {MAX_LOOKAHEAD} s")
        #: how far ahead of the clock the schedule runs, s (see the module docstring)
        self.lookahead = float(lookahead)
        self.channel = channel
        self.bitrate = bitrate
        self.nodes = list(nodes)
        self._listener = socket.socket(socket.AF_UNIX, socket.SOCK_SEQPACKET)
        try:
            self._listener.bind(socket_address(channel))
        except OSError as exc:
            self._listener.close()
            raise OSError(f"loopcan channel {channel!r} is taken ({exc.strerror or exc}): "
                          "another wire serves it; choose another name") from None
        self._listener.listen(backlog)
        self._listener.setblocking(False)
        self._clients: list[socket.socket] = []
        self._waiting: list[_Waiting] = []
        self._seq = 0
        self._in_flight: _Waiting | None = None
        self._busy_until = -math.inf
        self._epoch_offset = time.time() - time.monotonic()
        self._stop = threading.Event()
        self._thread: threading.Thread | None = None
        self._wake_r, self._wake_w = socket.socketpair()
        self._wake_r.setblocking(False)
        #: frames carried, frames a full client buffer lost, bits carried
        self.frames = 0
        self.overruns = 0
        self.bits = 0
        self.clients_seen = 0

    # -- life cycle -------------------------------------------------------------------------

    @property
    def clients(self) -> int:
        """Handles connected now."""
        return len(self._clients)

    @property
    def stopped(self) -> bool:
        return self._stop.is_set()

    def start(self) -> Wire:
        if self._thread is None:
            self._thread = threading.Thread(target=self.serve, name="loopcan-wire",
                                            daemon=True)
            self._thread.start()
        return self

    def stop(self) -> None:
        self._stop.set()
        with contextlib.suppress(OSError):
            self._wake_w.send(b"x")
        if self._thread is not None and self._thread is not threading.current_thread():
            self._thread.join(timeout=2.0)
            self._thread = None

    def close(self) -> None:
        """Stop, disconnect every handle and release the channel."""
        self.stop()
        for c in self._clients:
            c.close()
        self._clients.clear()
        self._listener.close()
        self._wake_r.close()
        self._wake_w.close()

    # -- the event loop ---------------------------------------------------------------------

    def serve(self, until: Callable[[], bool] | None = None,
              extra: Sequence[object] = (), on_extra: Callable[[object], None] | None = None
              ) -> None:
        """Run the wire until :meth:`stop` or ``until()``; ``extra`` objects with
        ``fileno()`` are watched too and ``on_extra(obj)`` called when one is readable (the
        simulated arm's process watches its parent's pipe this way)."""
        clock = time.monotonic
        ahead = self.lookahead
        while not self._stop.is_set():
            now = clock()
            self._advance(now + ahead)
            if until is not None and until():
                return
            wake = self._next_event() - ahead - now
            readers: list[object] = [self._listener, self._wake_r, *self._clients, *extra]
            try:
                ready, _, _ = select.select(readers, (), (), max(0.0, min(wake, 0.5)))
            except (OSError, ValueError):
                # a descriptor closed under us (a client or the parent's pipe): drop it
                self._clients = [c for c in self._clients if c.fileno() >= 0]
                continue
            t = clock()
            for r in ready:
                if r is self._listener:
                    self._accept()
                elif r is self._wake_r:
                    with contextlib.suppress(OSError):
                        self._wake_r.recv(64)
                elif r in extra:
                    if on_extra is not None:
                        on_extra(r)
                else:
                    self._read(r, t)  # type: ignore[arg-type]

    def _accept(self) -> None:
        while True:
            try:
                conn, _ = self._listener.accept()
            except (BlockingIOError, InterruptedError):
                return
            except OSError:
                return
            conn.setblocking(False)
            self._clients.append(conn)
            self.clients_seen += 1

    def _read(self, conn: socket.socket, t: float) -> None:
        for _ in range(64):
            try:
                packet = conn.recv(64)
            except (BlockingIOError, InterruptedError):
                return
            except OSError:
                packet = b""
            if not packet:
                self._drop(conn)
                return
            if len(packet) != frames.SIZE:
                log.warning("loopcan %s: dropped a packet of %d bytes", self.channel,
                            len(packet))
                continue
            _, arb, flags, dlc, data = frames.PACKET.unpack(packet)
            self.submit(arb, data[: min(dlc, 8)], flags, t, source=conn)

    def _drop(self, conn: socket.socket) -> None:
        if conn in self._clients:
            self._clients.remove(conn)
        conn.close()

    # -- arbitration and timing ---------------------------------------------------------------

    def submit(self, arbitration_id: int, data: bytes, flags: int, t: float,
               source: object = None) -> None:
        """A frame that wants the wire from monotonic time ``t`` on."""
        self._seq += 1
        self._waiting.append(_Waiting(t, self._seq, arbitration_id, bytes(data), flags, source))

    def _next_event(self) -> float:
        due = math.inf
        for n in self.nodes:
            due = min(due, n.next_due())
        if self._in_flight is not None:
            return min(due, self._busy_until)
        if self._waiting:
            return -math.inf
        return due

    def _advance(self, now: float) -> None:
        """Run the nominal schedule up to ``now`` (the clock plus the lookahead): node frames
        that fall due join the arbitration, transmissions end and deliver, the next winner
        starts."""
        while True:
            for n in self.nodes:
                while (due := n.next_due()) <= now:
                    out = n.pop_due(due)
                    if out is None:
                        break
                    self.submit(out[0], out[1], out[2], due, source=n)
            f = self._in_flight
            if f is not None:
                if self._busy_until > now:
                    return
                self._in_flight = None
                self._deliver(f, self._busy_until)
                continue  # a node may answer at once; the wire is free from _busy_until
            if not self._waiting:
                return
            start = max(self._busy_until, min(w.submitted for w in self._waiting))
            if start > now:
                return
            contenders = [w for w in self._waiting if w.submitted <= start]
            winner = min(contenders, key=lambda w: (w.arbitration_id, w.seq))
            self._waiting.remove(winner)
            bits = frame_bits(winner.arbitration_id, winner.data, winner.flags)
            self.bits += bits
            self._in_flight = winner
            self._busy_until = start + (bits / self.bitrate if self.bitrate else 0.0)

    def _deliver(self, f: _Waiting, t: float) -> None:
        self.frames += 1
        packet = frames.encode_parts(t + self._epoch_offset, f.arbitration_id, f.flags, f.data)
        for c in tuple(self._clients):
            if c is f.source:
                continue
            try:
                c.send(packet)
            except (BlockingIOError, InterruptedError):
                self.overruns += 1
            except OSError:
                self._drop(c)
        for n in self.nodes:
            if n is not f.source:
                n.on_frame(f.arbitration_id, f.data, f.flags, t)

