"""``LoopCanBus``: the python-can interface ``loopcan``, one handle on a :class:`~.wire.Wire`.

``can.Bus(interface="loopcan", channel="arm")`` connects to the wire named ``arm`` (another
process of this machine, or this one) over a ``SOCK_SEQPACKET`` Unix socket: one frame per
packet, nothing leaves the machine. ``send`` hands the frame to the wire, which transmits
it when it wins arbitration and delivers it, stamped with the time its transmission ended,
to every other handle; a handle does not receive its own frames (as a CAN controller
without self-reception). ``recv(timeout)`` waits on the socket (the interpreter lock is
released while it waits) and hands a frame over no earlier than its stamp: a wire that
runs ahead of the clock (its ``lookahead``) delivers frames before their transmission has
ended, and the handle holds each until then (at most :data:`MAX_HOLD`, whatever the stamp
says), so the receiver sees the timing of the wire. A wire that goes away is a
``CanOperationError``: the driver halts on it.
"""

from __future__ import annotations

import select
import socket
import time
from typing import Any

import can

from . import frames
from .address import socket_address

#: the longest a handle holds a frame stamped in the future, s (the wire's lookahead is at
#: most this; a clock stepped under the stamps can delay a frame no longer)
MAX_HOLD = 0.01


class LoopCanBus(can.BusABC):
    """A handle on the loopcan wire ``channel`` (see the module docstring). ``bitrate`` is
    accepted for python-can compatibility; the wire's own bit rate applies."""

    def __init__(self, channel: Any = "loopcan", can_filters: Any = None,
                 bitrate: int | None = None, connect_timeout: float = 2.0,
                 **kwargs: Any) -> None:
        address = socket_address(channel)
        sock = socket.socket(socket.AF_UNIX, socket.SOCK_SEQPACKET)
        sock.settimeout(connect_timeout)
        try:
            sock.connect(address)
        except OSError as exc:
            sock.close()
            raise can.CanInitializationError(
                f"loopcan channel {channel!r}: no wire answers ({exc.strerror or exc}); start "
                "one first (modelctl sim-arm --interface loopcan --channel NAME serves the "
                "simulated arm on one; python -m hardware.loopcan NAME a bare wire)") from None
        sock.settimeout(None)
        sock.setblocking(True)
        self._sock = sock
        self._fd = sock.fileno()
        self.channel_info = f"loopcan wire {channel!r}"
        self._channel = str(channel)
        self._open = True
        #: a frame received before its stamp, held until then
        self._held: can.Message | None = None
        super().__init__(channel=channel, can_filters=can_filters, **kwargs)

    def fileno(self) -> int:
        return self._fd

    def send(self, msg: can.Message, timeout: float | None = None) -> None:
        if not self._open:
            raise can.CanOperationError("loopcan: the handle is shut down")
        try:
            self._sock.send(frames.encode(msg))
        except OSError as exc:
            raise can.CanOperationError(f"loopcan channel {self._channel!r}: sending failed "
                                        f"({exc}); the wire is gone") from None

    def _recv_internal(self, timeout: float | None) -> tuple[can.Message | None, bool]:
        if not self._open:
            raise can.CanOperationError("loopcan: the handle is shut down")
        msg = self._held
        if msg is None:
            start = time.time()
            msg = self._receive(timeout)
            if msg is None:
                return None, False
            if timeout is not None:
                timeout -= time.time() - start
        else:
            self._held = None
        early = min(msg.timestamp - time.time(), MAX_HOLD)
        if early > 0.0:
            if timeout is not None and early > timeout:
                time.sleep(max(timeout, 0.0))
                self._held = msg
                return None, False
            time.sleep(early)
        return msg, False

    def _receive(self, timeout: float | None) -> can.Message | None:
        """The next frame from the wire as it came (None: none within ``timeout``)."""
        sock = self._sock
        try:
            if timeout is not None:
                ready, _, _ = select.select((sock,), (), (), max(timeout, 0.0))
                if not ready:
                    return None
            packet = sock.recv(64)
        except OSError as exc:
            raise can.CanOperationError(f"loopcan channel {self._channel!r}: receiving failed "
                                        f"({exc})") from None
        if not packet:
            raise can.CanOperationError(f"loopcan channel {self._channel!r}: the wire closed "
                                        "(its process ended)")
        return frames.decode(packet, self._channel)

    def recv_all(self, timeout: float | None) -> list[can.Message]:
        """Every frame already waiting (after waiting up to ``timeout`` s for the first), in
        one call: a listener that must keep up with a busy bus (the bus monitor) saves a
        wait per frame. Receive filters are not applied, and frames are not held until
        their stamps (a listener that judges them reads the stamps)."""
        first = self._held
        self._held = None
        if first is None:
            first = self._receive(timeout)
        if first is None:
            return []
        out = [first]
        sock = self._sock
        sock.setblocking(False)
        try:
            while True:
                try:
                    packet = sock.recv(64)
                except (BlockingIOError, InterruptedError):
                    break
                except OSError as exc:
                    raise can.CanOperationError(f"loopcan channel {self._channel!r}: "
                                                f"receiving failed ({exc})") from None
                if not packet:
                    break  # closed: the next recv reports it
                out.append(frames.decode(packet, self._channel))
        finally:
            sock.setblocking(True)
        return out

    def shutdown(self) -> None:
        if self._open:
            self._open = False
            self._sock.close()
        super().shutdown()
