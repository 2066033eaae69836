"""hardware.masters depends on nothing of modelctl but the seams and the Omni closed form."""

from __future__ import annotations

import subprocess
import sys

ALLOWED = {"modelctl", "modelctl.seams", "modelctl.errors", "modelctl.kinematics",
           "modelctl.kinematics.omni"}


def test_importing_the_masters_loads_only_the_seams_and_the_omni_kinematics():
    code = ("import sys, hardware.masters; "
            "print(' '.join(m for m in sys.modules if m.split('.')[0] in "
            "('modelctl', 'strategies', 'pinocchio', 'pyOpenHaptics')))")
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True,
                         check=True).stdout.split()
    assert set(out) <= ALLOWED, sorted(set(out) - ALLOWED)
    assert "modelctl.seams" in out
