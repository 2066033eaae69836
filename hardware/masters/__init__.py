"""The master devices, behind the :class:`modelctl.seams.Master` seam.

- :mod:`.omni` -- :class:`OmniMaster`, the Phantom Omni through OpenHaptics
  (``pip install modelctl[omni]``; imported only when opened).
- :mod:`.sim_omni` -- :class:`SimOmni`, the simulated Omni (thesis §3 kinematics, joint
  ranges of device-facts §6.4).
- :mod:`.replay` -- :class:`ReplayMaster`, a recorded CSV trajectory, and
  :func:`write_replay_csv`.
- :mod:`.omni_ranges` -- the Omni's joint ranges, home pose and workspace check.
- :mod:`.factory` -- :func:`open_master` (``omni``, ``sim``, ``replay:FILE``, plus kinds a
  caller registers).
- :mod:`.errors` -- :class:`MasterError` and its subclasses (all ``DeviceError``).

Every reading is ``MasterState(time, joints, buttons)``; for the Omni the joints are the raw
convention θ1 … θ6 with θ3 the absolute lower-arm angle, rad. This package depends on
nothing of modelctl but ``modelctl.seams`` and the pure-numpy ``modelctl.kinematics.omni``.
"""

from __future__ import annotations

from .errors import MasterError, MasterInputError, MasterUnavailableError
from .factory import BUILTIN_KINDS, MasterConstructor, open_master
from .omni import OmniMaster
from .omni_ranges import HOME, TOUCH_RANGES, OmniRanges
from .replay import ReplayMaster, read_replay_csv, write_replay_csv
from .sim_omni import SimOmni

__all__ = [
    "BUILTIN_KINDS",
    "HOME",
    "TOUCH_RANGES",
    "MasterConstructor",
    "MasterError",
    "MasterInputError",
    "MasterUnavailableError",
    "OmniMaster",
    "OmniRanges",
    "ReplayMaster",
    "SimOmni",
    "open_master",
    "read_replay_csv",
    "write_replay_csv",
]
