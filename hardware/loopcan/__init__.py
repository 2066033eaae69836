"""A CAN bus between processes on this machine, on loopback only (Unix sockets).

Linux's ``vcan`` is not available everywhere, and python-can's ``virtual`` bus stays inside
one process. ``loopcan`` is a python-can interface of modelctl's own (registered under
python-can's ``can.interface`` entry point, so ``can.Bus(interface="loopcan",
channel="arm")`` works in any process): every handle connects to one :class:`Wire`, a
process-local model of the CAN wire that arbitrates the frames by identifier, holds each
for its exact bit time at the configured bit rate, and delivers it to every other handle
(and to nodes simulated inside the wire's process, such as the simulated PowerCube
modules). Frames never leave the machine: the sockets are Unix-domain sockets in Linux's
abstract namespace (a channel name, no file), or at a file path.

- :mod:`.frames`: a CAN frame as bytes on the socket;
- :mod:`.address`: channel name → socket address;
- :mod:`.bus`: :class:`LoopCanBus`, the python-can interface (a client of the wire);
- :mod:`.wire`: :class:`Wire`, the wire itself (arbitration, bit time, delivery).
"""

from .bus import LoopCanBus
from .wire import Wire

__all__ = ["LoopCanBus", "Wire"]
