"""``modelctl fk`` and ``modelctl ik``: quick kinematics answers at the terminal.

``fk`` evaluates the URDF model (any arm); ``ik`` solves the thesis's closed form
(eq. 4.7-4.16) with the parameters configured beside the URDF and checks the answer
against the model and its joint limits.
"""

from __future__ import annotations

import argparse
import sys
from typing import TYPE_CHECKING

from modelctl.cli._common import add_urdf_argument, finite_float, load_arm, print_json
from modelctl.resources import ARM_URDF

if TYPE_CHECKING:
    from modelctl.config import RobotConfig
    from modelctl.model import RobotModel


def register(sub: argparse._SubParsersAction) -> None:
    f = sub.add_parser("fk", help="forward kinematics of the URDF model",
                       description="Tool (and cutter) pose of the URDF model for joint values q.")
    add_urdf_argument(f, ARM_URDF)
    f.add_argument("--q", type=float, nargs="+", required=True, metavar="Q",
                   help="one joint value per joint, in rad (or m), in URDF order (mimic and "
                   "locked joints have none)")
    f.add_argument("--frame", action="append", default=None, metavar="NAME",
                   help="report this frame (repeatable; default: [model] tool_frame and "
                   "cutter_frame, or the last link of the chain)")
    f.add_argument("--json", action="store_true", help="print one JSON object")
    f.set_defaults(run=run_fk)

    i = sub.add_parser("ik", help="closed-form inverse kinematics of the arm (eq. 4.7-4.16)",
                       description="Joint angles that put the tcp at a position with an "
                       "approach angle theta_d = q2 + q3 + q4 (rad, positive = pointing down).")
    add_urdf_argument(i, ARM_URDF)
    i.add_argument("--position", type=finite_float, nargs=3, required=True,
                   metavar=("X", "Y", "Z"), help="tcp position in the base frame (m)")
    i.add_argument("--approach", type=finite_float, required=True, metavar="A",
                   help="approach angle theta_d (rad)")
    i.add_argument("--elbow", choices=("up", "down"), default="up")
    i.add_argument("--reach", choices=("front", "back"), default="front",
                   help="'back' reaches over the base (theta1 = atan2(y, x) + pi)")
    i.add_argument("--q5", type=finite_float, default=0.0, help="wrist roll (rad, default 0)")
    i.add_argument("--json", action="store_true", help="print one JSON object")
    i.set_defaults(run=run_ik)


def _frames(model: RobotModel, cfg: RobotConfig, asked: list[str] | None) -> list[str]:
    if asked:
        return list(asked)
    names = [cfg.model.tool_frame or model.end_link()]
    if cfg.model.cutter_frame:
        names.append(cfg.model.cutter_frame)
    return names


def run_fk(args: argparse.Namespace) -> int:
    from modelctl.model import forward, frame_pose

    model, cfg = load_arm(args, ARM_URDF)
    q = model.check_q(args.q, "--q")
    ids = {name: model.frame_id(name) for name in _frames(model, cfg, args.frame)}
    ws = model.workspace()
    forward(model, ws, q)
    poses = {name: frame_pose(model, ws, fid) for name, fid in ids.items()}
    outside = [n for n, v, lo, hi in zip(model.joint_names, q, model.lower, model.upper,
                                         strict=True) if not lo <= v <= hi]
    if args.json:
        print_json({"urdf": str(model.urdf.path), "q": q.tolist(),
                    "outside_limits": outside,
                    "frames": {n: {"position": T[:3, 3].tolist(), "rotation": T[:3, :3].tolist()}
                               for n, T in poses.items()}})
    else:
        for name, T in poses.items():
            x, y, z = T[:3, 3]
            print(f"{name:<12} x {x: .6f}  y {y: .6f}  z {z: .6f}  m")
        name, T = next(iter(poses.items()))
        print(f"rotation of {name}:")
        for row in T[:3, :3]:
            print("  " + "  ".join(f"{v: .6f}" for v in row))
        if outside:
            print(f"note: outside the joint limits: {', '.join(outside)}")
    return 0


def run_ik(args: argparse.Namespace) -> int:
    import numpy as np

    from modelctl.errors import ConfigError
    from modelctl.kinematics import schunk
    from modelctl.model import forward, frame_pose

    model, cfg = load_arm(args, ARM_URDF)
    if cfg.analytic is None or cfg.analytic.kind != "schunk-dh":
        raise ConfigError(f"{model.urdf.path}: ik needs [analytic] kind = \"schunk-dh\" in the "
                          ".toml beside the URDF (the closed form of thesis §4)")
    if model.nv != 5:
        raise ConfigError(f"{model.urdf.path}: ik solves the 5-joint arm of thesis §4, "
                          f"this URDF has {model.nv} joints")
    params = schunk.SchunkDH(**cfg.analytic.params)
    q = schunk.ik(args.position, args.approach, elbow=args.elbow, reach=args.reach,
                  q5=args.q5, params=params)
    ws = model.workspace()
    forward(model, ws, q)
    reached = frame_pose(model, ws, model.frame_id(cfg.model.tool_frame or "tcp"))[:3, 3]
    residual = float(np.linalg.norm(reached - np.asarray(args.position)))
    outside = [n for n, v, lo, hi in zip(model.joint_names, q, model.lower, model.upper,
                                         strict=True) if not lo <= v <= hi]
    if args.json:
        print_json({"q": q.tolist(), "elbow": args.elbow, "reach": args.reach,
                    "model_position_residual_m": residual, "within_limits": not outside,
                    "outside_limits": outside})
    else:
        print("q  " + "  ".join(f"{v: .6f}" for v in q) + "  rad")
        print(f"model check: tcp within {residual:.1e} m of the target")
        if outside:
            print(f"outside the joint limits: {', '.join(outside)} "
                  "(try the other elbow or reach)", file=sys.stderr)
    return 1 if outside else 0
