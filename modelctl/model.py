"""The robot model: any serial-arm URDF, loaded once with Pinocchio.

Following Pinocchio's split, a :class:`RobotModel` is built once and never changes (the
kinematic tree, joint limits, frames, collision geometry), a :class:`Workspace` holds the
buffers one evaluation writes into and is reused every cycle, and the algorithms are
functions of both::

    model = RobotModel.from_urdf("urdf/schunk_5dof.urdf")
    ws = model.workspace()
    forward(model, ws, q)                       # joint and frame placements
    p = frame_position(model, ws, model.frame_id("tcp"))
    J = position_jacobian(model, ws, q, model.frame_id("tcp"))   # (3, nv), world-aligned

Joint values ``q`` are one number per degree of freedom (rad or m), in the order of
:attr:`RobotModel.joint_names`; a continuous joint is one angle here even though Pinocchio
stores it as (cos, sin). A mimic joint follows its leader (Pinocchio's mimic joints) and
has no value of its own; a locked joint (``lock``) is held at its value and leaves ``q``.
Meshes are found as :mod:`modelctl.packages` says. Nothing in this module knows the Schunk
arm or its joint count.
"""

from __future__ import annotations

import contextlib
import os
import tempfile
from collections.abc import Iterator, Mapping, Sequence
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np
import pinocchio as pin

from modelctl.errors import InputError, URDFError
from modelctl.packages import resolve_mesh, search_dirs
from modelctl.urdf import URDFInfo, read_urdf

#: Reference frame for point velocities: origin at the frame, axes of the world.
LOCAL_WORLD_ALIGNED = pin.ReferenceFrame.LOCAL_WORLD_ALIGNED


@contextlib.contextmanager
def _captured_stderr() -> Iterator[list[str]]:
    """Collect what C++ code (urdfdom's console) writes to file descriptor 2."""
    lines: list[str] = []
    with tempfile.TemporaryFile(mode="w+b") as tmp:
        saved = os.dup(2)
        os.dup2(tmp.fileno(), 2)
        try:
            yield lines
        finally:
            os.dup2(saved, 2)
            os.close(saved)
            tmp.seek(0)
            lines.extend(tmp.read().decode(errors="replace").splitlines())


def _readonly(values: np.ndarray) -> np.ndarray:
    out = np.array(values, dtype=float)
    out.setflags(write=False)
    return out


@dataclass(frozen=True, eq=False)
class RobotModel:
    """An immutable serial-arm model built from a URDF (see the module docstring)."""

    pin: pin.Model
    geometry: pin.GeometryModel
    urdf: URDFInfo
    joint_names: tuple[str, ...]
    #: per-DoF lower and upper position limits (rad or m); -inf/+inf for continuous joints
    lower: np.ndarray
    upper: np.ndarray
    velocity_limit: np.ndarray
    effort_limit: np.ndarray
    #: per-DoF index into Pinocchio's configuration vector, and whether it is (cos, sin)
    _q_index: tuple[int, ...] = field(repr=False)
    _unbounded: tuple[bool, ...] = field(repr=False)

    #: joints held at a fixed value (rad or m), not part of q
    locked: Mapping[str, float] = field(default_factory=dict)

    @classmethod
    def from_urdf(cls, path: str | Path, package_dirs: Sequence[str | Path] = (),
                  lock: Mapping[str, float] | None = None) -> RobotModel:
        """Load ``path``; every problem with the file raises one-line :class:`URDFError`.

        ``package_dirs`` come first where ``package://`` meshes are looked for;
        ``lock`` holds joints (and the mimic joints that follow them) at a value.
        """
        info = read_urdf(path)
        dirs = search_dirs(info.path, package_dirs)
        pin_dirs: list[str] = []
        for link, filename in info.collision_meshes:
            _, root = resolve_mesh(filename, info.path, dirs, link, package_dirs)
            if root is not None and str(root) not in pin_dirs:
                pin_dirs.append(str(root))
        mimic = any(j.mimic is not None for j in info.joints)
        with _captured_stderr() as console:
            try:
                model = pin.buildModelFromUrdf(str(info.path), mimic=mimic)
                geometry = pin.buildGeomFromUrdf(model, str(info.path),
                                                 pin.GeometryType.COLLISION,
                                                 package_dirs=pin_dirs)
            except (ValueError, RuntimeError) as exc:
                error = exc
            else:
                error = None
        if error is not None:
            detail = next((ln.strip() for ln in console if ln.strip().startswith("Error")),
                          str(error).splitlines()[0])
            raise URDFError(f"{info.path}: Pinocchio cannot build the model ({detail}); "
                            "fix the URDF") from None
        locked = dict(lock or {})
        if locked:
            model, geometry = _locked(model, geometry, info, locked)
        _name_geometry(geometry, model, info)
        q_index, unbounded, names = [], [], []
        for j in range(1, model.njoints):
            jm = model.joints[j]
            if jm.nv == 0:        # a mimic joint: it follows its leader
                continue
            if jm.nv != 1:
                raise URDFError(f"{info.path}: joint '{model.names[j]}' has {jm.nv} degrees of "
                                "freedom; modelctl supports 1-DoF joints only")
            q_index.append(jm.idx_q)
            unbounded.append(jm.nq == 2)
            names.append(model.names[j])
        lower = np.array([-np.inf if u else model.lowerPositionLimit[i]
                          for i, u in zip(q_index, unbounded, strict=True)])
        upper = np.array([np.inf if u else model.upperPositionLimit[i]
                          for i, u in zip(q_index, unbounded, strict=True)])
        return cls(model, geometry, info, tuple(names), _readonly(lower), _readonly(upper),
                   _readonly(model.velocityLimit), _readonly(model.effortLimit),
                   tuple(q_index), tuple(unbounded), locked)

    @property
    def velocity_map(self) -> np.ndarray | None:
        """(nvExtended, nv): Pinocchio's Jacobian columns of a model with mimic joints (one
        per joint, mimic joints included) times this give the columns per joint of ``q``
        (a mimic joint's column adds ``multiplier`` times to its leader's); None without
        mimic joints."""
        nv_ext = int(getattr(self.pin, "nvExtended", self.pin.nv))
        if nv_ext == self.pin.nv:
            return None
        mult = {j.name: j.mimic[1] for j in self.urdf.joints if j.mimic is not None}
        G = np.zeros((nv_ext, self.pin.nv))
        for j in range(1, self.pin.njoints):
            jm = self.pin.joints[j]
            G[jm.idx_vExtended, jm.idx_v] += mult.get(self.pin.names[j], 1.0)
        return G

    def end_link(self) -> str:
        """The last link of the chain: the leaf link behind the most joints of ``q``.

        Ties go to the deepest leaf (most links), then to the first in the file. This is
        the tool frame of a URDF whose configuration names none.
        """
        free = set(self.joint_names)
        parent = {j.child: j for j in self.urdf.joints}
        children = {j.parent for j in self.urdf.joints}
        best: tuple[int, int, int] | None = None
        name = self.urdf.links[-1]
        for order, link in enumerate(self.urdf.links):
            if link in children:
                continue
            moving = depth = 0
            k = link
            while k in parent:
                moving += parent[k].name in free
                depth += 1
                k = parent[k].parent
            key = (moving, depth, -order)
            if best is None or key > best:
                best, name = key, link
        return name

    # -- sizes and names ---------------------------------------------------------------
    @property
    def name(self) -> str:
        return self.urdf.robot_name

    @property
    def nv(self) -> int:
        """Number of degrees of freedom (length of ``q``)."""
        return self.pin.nv

    @property
    def frame_names(self) -> tuple[str, ...]:
        return tuple(f.name for f in self.pin.frames)

    def frame_id(self, name: str) -> int:
        """Index of frame ``name`` (a link or a fixed-joint child), with a clear error."""
        if not self.pin.existFrame(name):
            links = ", ".join(n for n in self.urdf.links)
            raise URDFError(f"{self.urdf.path}: has no frame '{name}' (links: {links}); "
                            "name a link of the URDF")
        return self.pin.getFrameId(name)

    def parent_joint(self, frame: int) -> int:
        """Index of the joint that moves ``frame`` (0 = fixed to the world)."""
        return int(self.pin.frames[frame].parentJoint)

    # -- joint values ------------------------------------------------------------------
    def check_q(self, q: object, what: str = "q") -> np.ndarray:
        """Return ``q`` as a float array of length :attr:`nv`, or raise :class:`InputError`."""
        try:
            arr = np.asarray(q, dtype=float)
        except (TypeError, ValueError):
            raise InputError(f"{what} must be {self.nv} numbers ({', '.join(self.joint_names)})"
                             ) from None
        if arr.shape != (self.nv,):
            got = arr.size if arr.ndim == 1 else f"an array of shape {arr.shape}"
            raise InputError(f"{what} needs {self.nv} joint values ({', '.join(self.joint_names)}"
                             f"), got {got}; give one value per joint, in rad or m")
        if not np.all(np.isfinite(arr)):
            bad = [n for n, v in zip(self.joint_names, arr, strict=True) if not np.isfinite(v)]
            raise InputError(f"{what} has non-finite values for {', '.join(bad)}; "
                             "give finite numbers")
        return arr

    def within_limits(self, q: np.ndarray, tol: float = 0.0) -> bool:
        return bool(np.all(q >= self.lower - tol) and np.all(q <= self.upper + tol))

    def to_pinocchio(self, q: np.ndarray, out: np.ndarray | None = None) -> np.ndarray:
        """Pinocchio's configuration vector for ``q`` (cos/sin for continuous joints).

        Without continuous joints that is ``q`` itself (no copy); otherwise it is written
        into ``out`` (allocated if None).
        """
        if self.pin.nq == self.nv:
            return q
        if out is None:
            out = np.empty(self.pin.nq)
        for k, (i, unbounded) in enumerate(zip(self._q_index, self._unbounded, strict=True)):
            if unbounded:
                out[i], out[i + 1] = np.cos(q[k]), np.sin(q[k])
            else:
                out[i] = q[k]
        return out

    def sample(self, rng: np.random.Generator, n: int) -> np.ndarray:
        """``n`` configurations drawn uniformly inside the joint limits, shape (n, nv)."""
        lo = np.where(np.isfinite(self.lower), self.lower, -np.pi)
        hi = np.where(np.isfinite(self.upper), self.upper, np.pi)
        return rng.uniform(lo, hi, size=(n, self.nv))

    def workspace(self) -> Workspace:
        return Workspace(self)


def _locked(model: pin.Model, geometry: pin.GeometryModel, info: URDFInfo,
            locked: dict[str, float]) -> tuple[pin.Model, pin.GeometryModel]:
    """The model with the joints of ``locked`` (and their mimic followers) held fixed."""
    joints = {j.name: j for j in info.joints}
    for name, value in list(locked.items()):
        joint = joints.get(name)
        if joint is None or joint.type == "fixed":
            movable = ", ".join(j.name for j in info.joints if j.type != "fixed")
            raise URDFError(f"{info.path}: cannot lock '{name}': not a movable joint of the "
                            f"URDF (movable: {movable}); correct [model] lock")
        if joint.mimic is not None and joint.mimic[0] not in locked:
            raise URDFError(f"{info.path}: cannot lock '{name}' alone: it mimics "
                            f"'{joint.mimic[0]}'; lock '{joint.mimic[0]}' instead")
        jid = model.getJointId(name)
        jm = model.joints[jid]
        if jm.nv == 1 and jm.nq == 1:
            lo, hi = model.lowerPositionLimit[jm.idx_q], model.upperPositionLimit[jm.idx_q]
            if not lo <= value <= hi:
                raise URDFError(f"{info.path}: [model] lock {name} = {value} is outside the "
                                f"joint's limits [{lo}, {hi}]; give a value inside them")
    for j in info.joints:             # followers of a locked leader are locked with it
        if j.mimic is not None and j.mimic[0] in locked and j.name not in locked:
            locked[j.name] = j.mimic[1] * locked[j.mimic[0]] + j.mimic[2]
    q_ref = pin.neutral(model)
    ids = []
    for name, value in locked.items():
        jid = model.getJointId(name)
        jm = model.joints[jid]
        if jm.nq == 1:
            q_ref[jm.idx_q] = value
        elif jm.nq == 2:
            q_ref[jm.idx_q], q_ref[jm.idx_q + 1] = np.cos(value), np.sin(value)
        ids.append(jid)
    return pin.buildReducedModel(model, geometry, sorted(ids), q_ref)


def _name_geometry(geometry: pin.GeometryModel, model: pin.Model, info: URDFInfo) -> None:
    """Name each collision object ``link/name`` after the URDF's ``<collision name=...>``.

    Pinocchio names them ``link_0, link_1, ...`` in file order; the URDF names are what a
    user wrote and what the safety configuration refers to.
    """
    counters: dict[str, int] = {}
    for obj in geometry.geometryObjects:
        link = model.frames[obj.parentFrame].name
        k = counters.get(link, 0)
        counters[link] = k + 1
        names = info.collision_names.get(link, ())
        label = names[k] if k < len(names) and names[k] else str(k)
        obj.name = f"{link}/{label}"


class Workspace:
    """Reusable buffers for one model: Pinocchio Data, geometry data, a configuration."""

    __slots__ = ("data", "geometry_data", "q_pin")

    def __init__(self, model: RobotModel) -> None:
        self.data = model.pin.createData()
        self.geometry_data = pin.GeometryData(model.geometry)
        self.q_pin = pin.neutral(model.pin)


# -- algorithms: functions of (model, workspace, ...) ---------------------------------------
def forward(model: RobotModel, ws: Workspace, q: np.ndarray) -> None:
    """Joint and frame placements for ``q`` into ``ws`` (``q`` is trusted: see check_q)."""
    pin.framesForwardKinematics(model.pin, ws.data, model.to_pinocchio(q, ws.q_pin))


def frame_pose(model: RobotModel, ws: Workspace, frame: int) -> np.ndarray:
    """World pose (4, 4) of ``frame`` after :func:`forward`."""
    return ws.data.oMf[frame].homogeneous


def frame_position(model: RobotModel, ws: Workspace, frame: int) -> np.ndarray:
    """World position (3,) of ``frame`` after :func:`forward` (a copy)."""
    return ws.data.oMf[frame].translation.copy()


def frame_jacobian(model: RobotModel, ws: Workspace, q: np.ndarray, frame: int,
                   reference: pin.ReferenceFrame = LOCAL_WORLD_ALIGNED) -> np.ndarray:
    """Frame Jacobian (6, nv): rows 0-2 linear velocity of the frame origin, 3-5 angular.

    With the default LOCAL_WORLD_ALIGNED reference, the linear rows are the point velocity
    of the frame origin in world axes, i.e. the Jacobian of the position (eq. 4.19 for the
    Schunk arm). Also updates the placements in ``ws`` for ``q``.
    """
    return pin.computeFrameJacobian(model.pin, ws.data, model.to_pinocchio(q, ws.q_pin), frame,
                                    reference)


def position_jacobian(model: RobotModel, ws: Workspace, q: np.ndarray, frame: int) -> np.ndarray:
    """Jacobian (3, nv) of the world position of ``frame`` with respect to ``q``."""
    return frame_jacobian(model, ws, q, frame)[:3]
