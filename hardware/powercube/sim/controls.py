"""What every front end of the simulated modules offers: inspection and fault injection.

:class:`NodeControls` wraps a :class:`~.node.SimNode` for the tests and tools that look
at the simulated arm or break it on purpose; each front end (threaded, lockstep) says how
it locks the node (:attr:`_lock`) and what time its modules' dynamics follow
(:meth:`_dynamics_now`).
"""

from __future__ import annotations

import contextlib
from typing import Any

from .. import protocol as p
from .module import SimModule
from .node import ModuleSnapshot, SimNode


class NodeControls:
    """Inspection and fault injection of one :class:`SimNode` (see the module docstring)."""

    node: SimNode
    _lock: Any = contextlib.nullcontext()

    def _dynamics_now(self) -> float:
        raise NotImplementedError

    # -- state ------------------------------------------------------------------------------

    @property
    def modules(self) -> dict[int, SimModule]:
        return self.node.modules

    @property
    def received(self) -> Any:
        """Received frames (arbitration id, data), newest last, bounded."""
        return self.node.received

    @property
    def replies_sent(self) -> int:
        return self.node.replies_sent

    @property
    def replies_dropped(self) -> int:
        return self.node.replies_dropped

    @property
    def frames_handled(self) -> int:
        return self.node.frames_handled

    def snapshot(self, module: int) -> ModuleSnapshot:
        """Consistent copy of a module's state, advanced to now."""
        with self._lock:
            return self.node.snapshot(module, self._dynamics_now())

    def all_halted(self) -> bool:
        """Every module has HALT set."""
        with self._lock:
            return self.node.all_halted()

    def forbidden_frames(self) -> list[tuple[int, bytes]]:
        """Frames the driver must never send in normal operation (save-to-flash, DEF_*
        writes, baud change; reference §9.6) that the modules received."""
        with self._lock:
            return self.node.forbidden_frames()

    # -- fault injection --------------------------------------------------------------------

    def rewrite_replies(self, module: int, prefix: bytes, replacement: bytes | None) -> None:
        """Every reply of ``module`` starting with ``prefix`` is replaced by ``replacement``
        (None: stop), e.g. a firmware that answers a SET without the 0x64 byte."""
        with self._lock:
            self.node.rewrite_replies(module, prefix, replacement)

    def drop_replies(self, module: int, count: int = 1) -> None:
        """Do not send the next ``count`` replies of ``module``."""
        with self._lock:
            self.node.drop_replies(module, count)

    def delay_replies(self, module: int, delay: float, count: int | None = None) -> None:
        """Send ``module``'s replies ``delay`` s late (the next ``count``, or all)."""
        with self._lock:
            self.node.delay_replies(module, delay, count)

    def silence(self, module: int, silent: bool = True) -> None:
        """``module`` stops answering (it still obeys commands and broadcasts)."""
        with self._lock:
            self.node.silence(module, silent)

    def inject_error(self, module: int, bits: int = int(p.State.TOW_ERROR)) -> None:
        """``module`` enters an error state (ERROR|HALT|``bits``; power bits add
        POWERFAULT) and stops; it latches until RESET (or a power cycle)."""
        with self._lock:
            self.node.inject_error(module, self._dynamics_now(), bits)

    def power_cycle(self, module: int | None = None) -> None:
        """Switch one module (or all) off and on: clears every fault, loses HOME."""
        with self._lock:
            self.node.power_cycle(self._dynamics_now(), module)

    def clear_faults(self) -> None:
        """Remove all injected reply faults (module error states stay latched)."""
        with self._lock:
            self.node.clear_faults()
