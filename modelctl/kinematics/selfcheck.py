"""What can be checked of an arm without a closed form: the model against itself.

For a URDF without ``[analytic]`` (any arm a user brings) ``modelctl validate`` has no
thesis formula to compare with. It still checks, for N configurations inside the joint
limits, that

- the frame Jacobian (Pinocchio) of the tool frame matches central finite differences of
  the model's own forward kinematics: the position rows against (p(q + h e_k) -
  p(q - h e_k)) / 2h, the angular rows against the rotation vector of
  R(q + h e_k) R(q - h e_k)^T / 2h (error O(h^2) + O(eps / h); with h = 1e-5 about
  1e-10, so the bound here is 1e-8);
- the batch forward kinematics (:class:`~modelctl.kinematics.chain.Chain`, used by the
  sphere model) matches Pinocchio's joint placements (same bound).
"""

from __future__ import annotations

import numpy as np
import pinocchio as pin

from modelctl.kinematics.chain import Chain
from modelctl.kinematics.crossval import Report
from modelctl.model import RobotModel, forward, frame_jacobian, frame_pose

#: finite-difference step (rad or m)
STEP = 1e-5
#: bound of the finite-difference figures (truncation and rounding of the differences)
FD_TOLERANCE = 1e-8


def validate_self(model: RobotModel, frame: str, q: np.ndarray) -> Report:
    """Jacobian against finite differences and batch FK against Pinocchio at ``q`` (N, nv)."""
    fid = model.frame_id(frame)
    ws = model.workspace()
    lin = ang = 0.0
    for qk in q:
        J = frame_jacobian(model, ws, qk, fid).copy()
        for k in range(model.nv):
            step = np.zeros(model.nv)
            step[k] = STEP
            forward(model, ws, qk + step)
            Tp = frame_pose(model, ws, fid).copy()
            forward(model, ws, qk - step)
            Tm = frame_pose(model, ws, fid).copy()
            dp = (Tp[:3, 3] - Tm[:3, 3]) / (2.0 * STEP)
            dw = pin.log3(Tp[:3, :3] @ Tm[:3, :3].T) / (2.0 * STEP)
            lin = max(lin, float(np.abs(dp - J[:3, k]).max()))
            ang = max(ang, float(np.abs(dw - J[3:, k]).max()))
    chain = Chain.from_model(model)
    R, p = chain.forward(q)
    batch = 0.0
    for n, qk in enumerate(q):
        forward(model, ws, qk)
        for j in range(1, model.pin.njoints):
            M = ws.data.oMi[j]
            batch = max(batch, float(np.abs(M.translation - p[n, j]).max()),
                        float(np.abs(M.rotation - R[n, j]).max()))
    report = Report("arm", str(model.urdf.path), tolerance=FD_TOLERANCE)
    report.errors = {"jacobian_linear_vs_fd": lin, "jacobian_angular_vs_fd": ang,
                     "batch_fk_vs_pinocchio": batch}
    report.notes = {"closed_form": "none ([analytic] not configured)", "frame": frame,
                    "configurations": int(q.shape[0])}
    return report
