"""The independent bus monitor (issue 7): a second channel beside the guard.

It listens on the CAN bus, decodes every motion frame (:mod:`.decoder`), rebuilds the
commanded configuration and judges it with the exact collision geometry of the URDF, the
table and the scene obstacles (:mod:`.collision`, :mod:`.judge`); on a violation it
broadcasts HALT and reports (:mod:`.monitor`). It shares no code with the guard's sphere
model.
"""

from modelctl.monitor.collision import CollisionScene, moving_objects, non_neighbour_pairs
from modelctl.monitor.decoder import CommandDecoder, Mode
from modelctl.monitor.judge import Judge, Judgement
from modelctl.monitor.monitor import BusMonitor, JointMap, MonitorBusError, Violation

__all__ = ["BusMonitor", "CollisionScene", "CommandDecoder", "JointMap", "Judge", "Judgement",
           "Mode", "MonitorBusError", "Violation", "moving_objects", "non_neighbour_pairs"]
