"""``LoopCanBus``: the python-can interface ``loopcan``, one handle on a :class:`~.wire.Wire`.

``can.Bus(interface="loopcan", channel="arm")`` connects to the wire named ``arm`` (another
process of this machine, or this one) over a ``SOCK_SEQPACKET`` Unix socket: one frame per
packet, nothing leaves the machine. ``send`` hands the frame to the wire, which transmits
it when it wins arbitration and delivers it, stamped with the time its transmission ended,
to every other handle; a handle does not receive its own frames (as a CAN controller
without self-reception). ``recv(timeout)`` waits on the socket (the interpreter lock is
released while it waits). A wire that goes away is a ``CanOperationError``: the driver
halts on it.
"""

from __future__ import annotations

import select
import socket
from typing import Any

import can

from . import frames
from .address import socket_address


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
        sock = self._sock
        try:
            if timeout is not None:
                ready, _, _ = select.select((sock,), (), (), max(timeout, 0.0))
                if not ready:
                    return None, False
            packet = sock.recv(64)
        except OSError as exc:
            raise can.CanOperationError(f"loopcan channel {self._channel!r}: receiving failed "
                                        f"({exc})") from None
        if not packet:
            raise can.CanOperationError(f"loopcan channel {self._channel!r}: the wire closed "
                                        "(its process ended)")
        return frames.decode(packet, self._channel), False

    def recv_all(self, timeout: float | None) -> list[can.Message]:
        """Every frame already waiting (after waiting up to ``timeout`` s for the first), in
        one call: a listener that must keep up with a busy bus (the bus monitor) saves a
        wait per frame. Receive filters are not applied."""
        first, _ = self._recv_internal(timeout)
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
