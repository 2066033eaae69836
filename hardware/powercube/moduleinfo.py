"""``ModuleInfo``: what the driver's probe read from one PowerCube module (protocol
reference §10 step 2): firmware, serial, config words, state and limits."""

from __future__ import annotations

from dataclasses import dataclass

from . import protocol as p
from .limits import Limits


@dataclass(frozen=True)
class ModuleInfo:
    """What :meth:`PowerCube.probe` read from one module (protocol reference §10 step 2)."""

    module_id: int
    version: int
    serial: int
    def_config: int
    act_config: int
    setup: int | None
    state: int
    module_limits: Limits
    default_limits: Limits

    @property
    def is_linear(self) -> bool:
        """Module type from DEF_CONFIG's LINEAR bit (ref §3.2)."""
        return bool(self.def_config & p.Config.LINEAR)

    @property
    def sync_motion(self) -> bool:
        return bool(self.act_config & p.Config.SYNC_MOTION)

    def describe(self) -> str:
        """One log line: firmware, serial, type, config, state, active and default limits."""
        lim, dfl = self.module_limits, self.default_limits
        return (
            f"module {self.module_id}: firmware 0x{self.version:04X} serial {self.serial} "
            f"{'linear' if self.is_linear else 'rotary'} config 0x{self.act_config:08X} "
            f"(SYNC_MOTION {self.sync_motion}, "
            f"WATCHDOG {bool(self.act_config & p.Config.WATCHDOG_ENABLE)}) "
            f"state {p.state_names(self.state)} limits pos [{lim.min_pos:g}, {lim.max_pos:g}] "
            f"vel {lim.max_vel:g} acc {lim.max_acc:g} (defaults pos [{dfl.min_pos:g}, "
            f"{dfl.max_pos:g}] vel {dfl.max_vel:g} acc {dfl.max_acc:g})")
