"""Cross-validation of the thesis's closed forms against the URDF model.

For N configurations drawn inside the model's joint limits this measures, for the arm,
the largest difference between the analytic and the Pinocchio tool pose and position
Jacobian, and the IK-then-FK round trip on both elbows; for the Omni, the analytic FK
against its URDF, the IK round trip, the Jacobian against the model, and J J^-1 - I.
Every figure is a maximum absolute error in metres (positions), m/rad (Jacobians) or a
pure number (rotation matrices, J J^-1 - I). ``modelctl validate`` prints this report.
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

from modelctl.config import RobotConfig
from modelctl.errors import URDFError
from modelctl.kinematics import omni, schunk
from modelctl.model import RobotModel, forward, frame_pose, position_jacobian

#: The bound every figure must stay below (m, m/rad, or unitless).
TOLERANCE = 1e-9


@dataclass
class Report:
    """Named maxima of one device, each checked against :data:`TOLERANCE`."""

    device: str
    urdf: str
    errors: dict[str, float] = field(default_factory=dict)
    notes: dict[str, int | str] = field(default_factory=dict)
    #: the bound of this report's figures
    tolerance: float = TOLERANCE

    @property
    def failed(self) -> list[str]:
        return [k for k, v in self.errors.items() if not (v < self.tolerance)]

    @property
    def ok(self) -> bool:
        return not self.failed

    def as_dict(self) -> dict[str, object]:
        return {"urdf": self.urdf, **self.errors, **self.notes, "ok": self.ok}


def _require(model: RobotModel, config: RobotConfig, kind: str, nv: int) -> dict[str, float]:
    where = model.urdf.path
    if config.analytic is None or config.analytic.kind != kind:
        raise URDFError(f"{where}: its configuration has no [analytic] kind = \"{kind}\"; "
                        "add the section to the .toml beside the URDF")
    if model.nv != nv:
        raise URDFError(f"{where}: has {model.nv} joints ({', '.join(model.joint_names)}) but "
                        f"the '{kind}' closed form has {nv}; point --urdf at a matching arm")
    return config.analytic.params


def validate_schunk(model: RobotModel, config: RobotConfig, q: np.ndarray) -> Report:
    """Analytic Schunk kinematics (eq. 4.6, 4.7-4.16, 4.19) against ``model`` at ``q`` (N, 5)."""
    params = schunk.SchunkDH(**_require(model, config, "schunk-dh", 5))
    tool = model.frame_id(config.model.tool_frame)
    cutter = model.frame_id(config.model.cutter_frame) if config.model.cutter_frame else None
    ws = model.workspace()
    n = q.shape[0]
    T_model = np.empty((n, 4, 4))
    J_model = np.empty((n, 3, model.nv))
    cut_model = np.empty((n, 3))
    for i in range(n):
        J_model[i] = position_jacobian(model, ws, q[i], tool)   # also updates the placements
        forward(model, ws, q[i])
        T_model[i] = frame_pose(model, ws, tool)
        if cutter is not None:
            cut_model[i] = frame_pose(model, ws, cutter)[:3, 3]
    T = schunk.fk(q, params, wrist="roll")
    report = Report("schunk", str(model.urdf.path))
    e = report.errors
    e["fk_max_error_m"] = float(np.abs(T[:, :3, 3] - T_model[:, :3, 3]).max())
    e["fk_rotation_max_error"] = float(np.abs(T[:, :3, :3] - T_model[:, :3, :3]).max())
    if cutter is not None:
        e["cutter_max_error_m"] = float(np.abs(schunk.cutter_tip(q, params) - cut_model).max())
    e["jacobian_max_error"] = float(np.abs(schunk.jacobian(q, params) - J_model[:, :, :4]).max())
    e["jacobian_joint5_max"] = float(np.abs(J_model[:, :, 4]).max())

    p = T[:, :3, 3]
    approach = q[:, 1] + q[:, 2] + q[:, 3]
    horizontal = (params.a2 * np.cos(q[:, 1]) + params.a3 * np.cos(q[:, 1] + q[:, 2])
                  + params.a4 * np.cos(approach))
    ik_pos = ik_app = 0.0
    unreachable = 0
    for reach, mask in (("front", horizontal >= 0), ("back", horizontal < 0)):
        for elbow in ("up", "down"):
            qi, ok = schunk.ik_batch(p[mask], approach[mask], elbow, reach, params)
            unreachable += int(np.count_nonzero(~ok))
            if np.any(ok):
                back = schunk.position(qi[ok], params)
                ik_pos = max(ik_pos, float(np.abs(back - p[mask][ok]).max()))
                got = qi[ok, 1] + qi[ok, 2] + qi[ok, 3]
                ik_app = max(ik_app, float(np.abs(schunk.wrap(got - approach[mask][ok])).max()))
    e["ik_max_error_m"] = ik_pos
    e["ik_max_approach_error_rad"] = ik_app
    # every sample is a reachable target by construction: an unreachable verdict is a failure
    e["ik_unreachable_fraction"] = unreachable / max(1, 2 * n)
    report.notes["ik_round_trips"] = 2 * n
    return report


def validate_omni(model: RobotModel, config: RobotConfig, q: np.ndarray,
                  singular_tol: float = 1e-6) -> Report:
    """Analytic Omni kinematics (eq. 3.1-3.16) against ``model`` at URDF joints ``q`` (N, >=3)."""
    p = _require(model, config, "omni-jarillo", model.nv)
    if model.nv < 3:
        raise URDFError(f"{model.urdf.path}: the Omni model needs at least the 3 armature joints")
    g = omni.OmniGeometry(**p)
    tool = model.frame_id(config.model.tool_frame)
    ws = model.workspace()
    n = q.shape[0]
    P_model = np.empty((n, 3))
    J_model = np.empty((n, 3, 3))
    for i in range(n):
        J_model[i] = position_jacobian(model, ws, q[i], tool)[:, :3]
        P_model[i] = ws.data.oMf[tool].translation
    theta = omni.from_model_q(q[:, :3])
    # d(model joints)/d(theta): elbow = theta3 - theta2
    dq_dtheta = np.array([[1.0, 0.0, 0.0], [0.0, 1.0, 0.0], [0.0, -1.0, 1.0]])
    report = Report("omni", str(model.urdf.path))
    e = report.errors
    P = omni.fk(theta, g)
    e["fk_max_error_m"] = float(np.abs(P - P_model).max())
    J = omni.jacobian(theta, g)
    e["jacobian_max_error"] = float(np.abs(J - J_model @ dq_dtheta).max())
    back, ok = omni.ik_batch(P, g)
    e["ik_unreachable_fraction"] = float(np.count_nonzero(~ok)) / max(1, n)
    e["ik_max_error_m"] = float(np.abs(omni.fk(back[ok], g) - P[ok]).max()) if ok.any() else 0.0
    rho, stretch = omni.singularity_measures(theta, g)
    regular = (np.abs(rho) >= singular_tol) & (np.abs(stretch) >= singular_tol)
    if regular.any():
        G = omni.jacobian_inverse(theta[regular], g, tol=singular_tol)
        e["jacobian_inverse_max_error"] = float(np.abs(J[regular] @ G - np.eye(3)).max())
    else:
        e["jacobian_inverse_max_error"] = 0.0
    report.notes["singular_samples"] = int(np.count_nonzero(~regular))
    return report
