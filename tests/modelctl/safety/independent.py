"""An independent check of the safety rules for the shipped arm, for the property tests.

Nothing here uses the code under test for kinematics: the link frames come from the DH
table of the thesis built from elementary motions (as in the kinematics tests), the sphere
distances are brute force over all pairs, and the exact geometry check is Pinocchio/coal
on the URDF's own collision primitives. Only data is shared (the sphere centres and radii
in their link frames, the limits of the URDF).
"""

from __future__ import annotations

import numpy as np
import pinocchio as pin

D1, A2, A3, A4 = 0.268, 0.190, 0.170, 0.3623
ROLL_FLANGE = 0.182        # joint 5 sits on the a4 line, 0.182 m from the joint-4 axis


def _rz(t: float) -> np.ndarray:
    c, s = np.cos(t), np.sin(t)
    return np.array([[c, -s, 0, 0], [s, c, 0, 0], [0, 0, 1, 0], [0, 0, 0, 1.0]])


def _rx(t: float) -> np.ndarray:
    c, s = np.cos(t), np.sin(t)
    return np.array([[1, 0, 0, 0], [0, c, -s, 0], [0, s, c, 0], [0, 0, 0, 1.0]])


def _t(x: float = 0.0, z: float = 0.0) -> np.ndarray:
    T = np.eye(4)
    T[0, 3], T[2, 3] = x, z
    return T


def link_frames(q: np.ndarray) -> list[np.ndarray]:
    """World poses of base_link, link1 .. link5 (the frames of the URDF's joints)."""
    T1 = _rz(q[0]) @ _t(z=D1) @ _rx(-np.pi / 2)      # DH A1, A2, A3 of Table 4.1
    T2 = _rz(q[1]) @ _t(x=A2)
    T3 = _rz(q[2]) @ _t(x=A3)
    f1 = _rz(q[0])
    f2 = T1 @ _rz(q[1])
    f3 = T1 @ T2 @ _rz(q[2])
    f4 = T1 @ T2 @ T3 @ _rz(q[3])
    f5 = f4 @ _t(x=ROLL_FLANGE) @ _rx(q[4])
    return [np.eye(4), f1, f2, f3, f4, f5]


def cutter_tip(q: np.ndarray) -> np.ndarray:
    f4 = link_frames(q)[4]
    return (f4 @ np.array([A4 + 0.082, 0.0, 0.0, 1.0]))[:3]


def sphere_centres(q: np.ndarray, spheres) -> np.ndarray:
    frames = link_frames(q)
    return np.array([(frames[j] @ np.append(c, 1.0))[:3]
                     for j, c in zip(spheres.joints, spheres.local, strict=True)])


def violations(q: np.ndarray, q_prev: np.ndarray, dt: float, arm, spheres, z_min: float,
               limit_margin: float, buffer: float) -> list[str]:
    """Every rule q breaks, judged independently (empty list = safe)."""
    out = []
    lo, hi = arm.lower + limit_margin, arm.upper - limit_margin
    if np.any(q < lo - 1e-12) or np.any(q > hi + 1e-12):
        out.append("joint limit")
    if np.any(np.abs(q - q_prev) > arm.velocity_limit * dt + 1e-12):
        out.append("velocity")
    c = sphere_centres(q, spheres)
    moving = spheres.joints != 0
    if np.any(c[moving, 2] - spheres.radii[moving] < z_min - 1e-12):
        out.append("sphere below the table")
    if cutter_tip(q)[2] < z_min - 1e-12:
        out.append("cutter tip below the table")
    parents = arm.pin.parents
    for i in range(len(c)):
        for j in range(i + 1, len(c)):
            a, b = int(spheres.joints[i]), int(spheres.joints[j])
            if a == b or parents[a] == b or parents[b] == a:
                continue
            if np.linalg.norm(c[i] - c[j]) < spheres.radii[i] + spheres.radii[j] + buffer - 1e-12:
                out.append(f"spheres {spheres.names[i]} and {spheres.names[j]} overlap")
    return out


class GeometryCheck:
    """Exact collision check (coal) between the collision primitives of non-neighbouring links."""

    def __init__(self, arm) -> None:
        self.arm = arm
        self.geom = arm.geometry.copy()
        parents = arm.pin.parents
        objs = list(self.geom.geometryObjects)
        for i in range(len(objs)):
            for j in range(i + 1, len(objs)):
                a, b = int(objs[i].parentJoint), int(objs[j].parentJoint)
                if a != b and parents[a] != b and parents[b] != a:
                    self.geom.addCollisionPair(pin.CollisionPair(i, j))
        self.data = pin.GeometryData(self.geom)
        for request in self.data.collisionRequests:
            # without contacts coal's boolean-only path misses some deep penetrations
            request.enable_contact = True
        self.pdata = arm.pin.createData()

    def collides(self, q: np.ndarray) -> bool:
        return bool(pin.computeCollisions(self.arm.pin, self.pdata, self.geom, self.data, q,
                                          False))
