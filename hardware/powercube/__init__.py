"""Schunk/amtec PowerCube modules over CAN through python-can, and a simulated arm.

``protocol`` (frames as bytes), ``driver`` (:class:`PowerCube`, the ``PCube_*`` calls of
thesis Appendix 1), ``arm`` (:class:`PowerCubeArm`, the control loop's Arm seam),
``initstring`` (vendor init strings → python-can), ``budget`` (bus time per cycle) and
``sim`` (simulated modules on their own bus and thread). See ``docs/powercube-driver.md``.
"""

from .arm import ArmConfig, ArmState, Gripper, PowerCubeArm
from .driver import CyclicStep, DriverOptions, Limits, ModuleInfo, PowerCube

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
