"""Schunk/amtec PowerCube modules over CAN through python-can, and a simulated arm.

``protocol`` (frames as bytes), ``transport`` (request/reply matching, resynchronisation,
retries, the halt latch), ``driver`` (:class:`PowerCube`, the ``PCube_*`` calls of thesis
Appendix 1), ``cyclic`` (:class:`CyclicStep`, the loop's command), ``gripper``, ``arm``
(:class:`PowerCubeArm`, the control loop's Arm seam), ``initstring`` (vendor init strings
→ python-can), ``budget`` (bus time per cycle) and ``sim`` (simulated modules on their own
bus and thread). See ``docs/powercube-driver.md``.
"""

from .arm import ArmConfig, ArmState, PowerCubeArm
from .cyclic import CyclicStep
from .driver import Limits, ModuleInfo, PowerCube
from .gripper import Gripper
from .options import DriverOptions

__all__ = [
    "ArmConfig",
    "ArmState",
    "CyclicStep",
    "DriverOptions",
    "Gripper",
    "Limits",
    "ModuleInfo",
    "PowerCube",
    "PowerCubeArm",
]
