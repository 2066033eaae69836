"""The input vector u of eq. 6.3: which Phantom Omni angle drives which arm joint.

    u = (θm1, θm2, 0, θm3 - θm2 - π/2, θm4)                                  (eq. 6.3)

with the Omni's angles in the thesis's (OpenHaptics "raw") convention: θm1 waist, θm2
shoulder, θm3 the ABSOLUTE lower-arm angle, θm4 gimbal yaw (``MasterState.joints[0:4]``).

What it means (derived independently from the two linkages, and proved numerically against
the URDF models by ``tests/strategies/test_omni_input.py``):

- u1 = θm1: the Omni's waist turns its armature about the vertical, like the arm's base.
- u2 = θm2: the shoulder is the elevation of the Omni's upper arm above the horizontal
  (eq. 3.1: the elbow sits at L1·(cos θ2, sin θ2) in the armature's vertical plane).
- u3 = 0: arm joint 3 is not driven; with q3 = 0 the arm's links a2 and a3 are one
  straight "upper arm" of 0.36 m and the arm becomes a two-link arm like the Omni's.
- u4 = θm3 - θm2 - π/2: the lower arm points along (sin θ3, -cos θ3) (eq. 3.1), i.e. at the
  elevation θ3 - π/2; minus the upper arm's elevation θ2 that is the angle of the lower arm
  relative to the straight extension of the upper arm (0 = arm stretched, negative = bent
  down). θm3 - θm2 alone is the Touch/URDF relative elbow (0 with the lower arm orthogonal
  to the upper arm), so u4 is the relative elbow minus π/2. It drives arm joint 4, the
  angle of link a4 relative to the straight a2-a3 line, which has the same meaning.
- u5 = θm4: the gimbal's yaw turns the stylus about the Omni's lower arm; arm joint 5 rolls
  the cutter about link a4. Same axis role.

So with K = diag(k1, -1, 0, -1, k5) the arm's upper arm and forearm take the elevations of
the Omni's upper and lower arm: the arm copies the posture of the Omni's armature (the
Omni's 135/135 mm links become 360/444 mm). Eq. 6.3 is correct as printed.
"""

from __future__ import annotations

import math

import numpy as np

#: number of entries of u (one per arm joint of the thesis's 5-DOF arm)
SIZE = 5
HALF_PI = 0.5 * math.pi


def omni_u(joints: np.ndarray, out: np.ndarray) -> np.ndarray:
    """Write u of eq. 6.3 for the Omni reading ``joints`` (θ1..θ6, rad) into ``out`` (5,)."""
    out[0] = joints[0]
    out[1] = joints[1]
    out[2] = 0.0
    out[3] = joints[2] - joints[1] - HALF_PI
    out[4] = joints[3]
    return out
