"""``modelctl arm check-directions``: learn each joint's sign before the first move.

From the current pose, after the user confirms the area is clear, each joint in turn moves by
a small positive step (default +0.05 rad at 10 % of its velocity limit), the model says which
way the cutter tip should have moved, the user confirms or denies it, the joint moves back,
and any sign learned is written into the ``[arm]`` section of the ``.toml`` beside the URDF
with the date (atomically). Nothing moves unless the safety guard accepts the step, the
return and every streamed cycle. Answers are injectable (``--yes``, ``--answers``) so that
the command is testable without a terminal; ``--sim`` runs it on the simulated arm.
"""

from __future__ import annotations

import argparse
import datetime
import math
import time
from collections.abc import Callable, Sequence
from pathlib import Path
from typing import TYPE_CHECKING, Any

from modelctl.cli._common import add_urdf_argument, finite_float
from modelctl.errors import ModelctlError

if TYPE_CHECKING:
    import numpy as np

Ask = Callable[[str], bool]


class DirectionCheckError(ModelctlError):
    """The check could not run safely (the guard refused a step, or the user stopped)."""


def register(subparsers: Any) -> None:
    parser = subparsers.add_parser("arm", help="PowerCube arm tools (check-directions)",
                                   description=__doc__.splitlines()[0])
    sub = parser.add_subparsers(dest="arm_command", metavar="ARM_COMMAND")
    sub.required = True
    check = sub.add_parser("check-directions", help="learn the sign of every joint",
                           description=__doc__.splitlines()[0])
    add_urdf_argument(check, "schunk_5dof.urdf")
    check.add_argument("--step", type=finite_float, default=0.05,
                       help="positive test step per joint, rad (default 0.05)")
    check.add_argument("--speed", type=finite_float, default=0.1,
                       help="fraction of the velocity limit (default 0.1)")
    check.add_argument("--sim", action="store_true", help="use the simulated arm")
    check.add_argument("--sim-reverse", type=int, action="append", default=[], metavar="J",
                       help="with --sim: mount joint J (1-based) reversed")
    check.add_argument("--yes", action="store_true", help="answer yes to every question")
    check.add_argument("--answers", default=None,
                       help="comma-separated y/n answers, in order (for scripts and tests)")
    check.add_argument("--dry-run", action="store_true",
                       help="report the signs but do not write the configuration")
    check.set_defaults(run=run)


def describe_motion(delta: np.ndarray, rot0: np.ndarray | None = None,
                    rot1: np.ndarray | None = None) -> str:
    """'the cutter tip should move down by 1.2 cm' for a displacement (m, base frame); below
    2 mm (a roll about the tool axis) the rotation of the tool frame is described instead."""
    import numpy as np

    if float(np.abs(delta).max()) < 0.002 and rot0 is not None and rot1 is not None:
        rel = rot0.T @ rot1  # rotation in the tool frame
        w = np.array([rel[2, 1] - rel[1, 2], rel[0, 2] - rel[2, 0], rel[1, 0] - rel[0, 1]])
        angle = float(np.arctan2(np.linalg.norm(w) / 2.0, (np.trace(rel) - 1.0) / 2.0))
        k = int(np.argmax(np.abs(w)))
        turn = "counter-clockwise" if w[k] > 0 else "clockwise"
        return (f"the tool should turn {turn} by {np.degrees(angle):.1f}° about its "
                f"{'xyz'[k]} axis, seen from the tip of that axis")
    axis = int(np.argmax(np.abs(delta)))
    names = (("forward", "back"), ("left", "right"), ("up", "down"))[axis]
    word = names[0] if delta[axis] > 0 else names[1]
    return f"the cutter tip should move {word} by {abs(delta[axis]) * 100:.1f} cm"


def check_directions(arm: Any, model: Any, guard: Any, signs: Sequence[int], ask: Ask,
                     say: Callable[[str], None], *, step: float = 0.05, speed: float = 0.1,
                     rate_hz: float = 50.0, frame: str = "cutter_tip",
                     sleep: Callable[[float], None] = time.sleep) -> tuple[int, ...]:
    """Move each joint by +``step`` and back (see the module docstring); returns the signs
    learned (``signs`` with the denied joints flipped). ``arm`` is a started Arm, ``guard`` a
    :class:`~modelctl.safety.guard.SafetyGuard`; ``sleep`` paces the streamed cycles (the
    arm's clock: ``time.sleep`` on hardware, ``SimClock.sleep`` in a simulation)."""
    import numpy as np

    from modelctl.model import forward, frame_pose

    if not (0 < step <= 0.2) or not (0 < speed <= 0.5):
        raise DirectionCheckError(f"--step {step} must be in (0, 0.2] rad and --speed {speed} "
                                  "in (0, 0.5]")
    ws = model.workspace()
    fid = model.frame_id(frame)
    dt = 1.0 / rate_hz
    learned = list(signs)
    if not ask("Is the area around the arm clear, and is the emergency stop at hand? [y/n]"):
        raise DirectionCheckError("stopped: the area is not clear; nothing moved")
    for i in range(len(learned)):
        q0 = np.array(arm.read().q, dtype=float)
        q1 = q0.copy()
        q1[i] += step
        duration = step / (speed * float(model.velocity_limit[i]))
        for a, b in ((q0, q1), (q1, q0)):
            verdict = guard.check(a, b, duration)
            if not verdict.ok:
                raise DirectionCheckError(
                    f"joint {i + 1}: the guard refuses the test step ({verdict.status}: "
                    f"{verdict.detail}); move the arm to a freer pose first; nothing moved")
        forward(model, ws, q0)
        pose0 = frame_pose(model, ws, fid).copy()
        forward(model, ws, q1)
        pose1 = frame_pose(model, ws, fid).copy()
        text = describe_motion(pose1[:3, 3] - pose0[:3, 3], pose0[:3, :3], pose1[:3, :3])
        if not ask(f"Joint {i + 1}: move by +{step:g} rad now? [y/n]"):
            raise DirectionCheckError(f"stopped before joint {i + 1}; signs unchanged")
        _stream(arm, guard, q0, q1, duration, dt, sleep)
        moved_right = ask(f"Joint {i + 1}: {text}. Did it? [y/n]")
        _stream(arm, guard, q1, q0, duration, dt, sleep)
        if not moved_right:
            learned[i] = -learned[i]
            say(f"joint {i + 1}: the module moves the other way; sign {learned[i]:+d}")
        else:
            say(f"joint {i + 1}: direction confirmed, sign {learned[i]:+d}")
    return tuple(learned)


def _stream(arm: Any, guard: Any, a: np.ndarray, b: np.ndarray, duration: float,
            dt: float, sleep: Callable[[float], None]) -> None:
    """Stream a straight line from ``a`` to ``b`` in ``duration``; every cycle guarded."""
    n = max(1, math.ceil(duration / dt))
    prev = a
    for k in range(1, n + 1):
        q = a + (b - a) * (k / n)
        verdict = guard.check(prev, q, dt)
        if not verdict.ok:
            arm.halt(f"check-directions: guard refused a cycle ({verdict.status})")
            raise DirectionCheckError(f"the guard refused a cycle ({verdict.status}: "
                                      f"{verdict.detail}); the arm was halted")
        arm.send(q, dt)
        sleep(dt)
        prev = q
    for _ in range(5):  # hold the end point while the last steps finish
        arm.send(b, dt)
        sleep(dt)


def _answers(args: argparse.Namespace) -> Ask:
    if args.yes:
        return lambda prompt: (print(prompt, "y"), True)[1]
    if args.answers is not None:
        queue = [a.strip().lower() for a in args.answers.split(",") if a.strip()]
        if any(a not in ("y", "n") for a in queue):
            raise DirectionCheckError(f"--answers {args.answers!r}: give y or n, comma-separated")

        def scripted(prompt: str) -> bool:
            if not queue:
                raise DirectionCheckError(f"--answers ran out at: {prompt}")
            answer = queue.pop(0)
            print(prompt, answer)
            return answer == "y"
        return scripted
    return lambda prompt: input(prompt + " ").strip().lower() in ("y", "yes")


def run(args: argparse.Namespace) -> int:
    import dataclasses

    from hardware.powercube.arm import PowerCubeArm
    from hardware.powercube.settings import read_arm_settings, toml_beside, write_signs
    from hardware.powercube.sim import start_lockstep_arm, thesis_arm_specs
    from modelctl.config import load_config
    from modelctl.model import RobotModel
    from modelctl.resources import ARM_URDF, shipped_urdf
    from modelctl.safety.guard import SafetyGuard

    urdf = args.urdf or shipped_urdf(ARM_URDF)
    model = RobotModel.from_urdf(urdf)
    guard = SafetyGuard.from_config(model, load_config(urdf))
    toml = toml_beside(urdf)
    settings = read_arm_settings(toml)
    ask = _answers(args)
    config = settings.arm_config(model.lower, model.upper, model.velocity_limit)
    session = None
    sleep: Callable[[float], None] = time.sleep
    if args.sim:
        from modelctl.clock import SimClock

        specs = thesis_arm_specs(settings.joint_ids, settings.gripper_id)
        for j in args.sim_reverse:
            if not 1 <= j <= len(settings.joint_ids):
                raise DirectionCheckError(f"--sim-reverse {j}: give a joint 1…"
                                          f"{len(settings.joint_ids)}")
            specs[j - 1] = dataclasses.replace(specs[j - 1], direction=-1)
        clock = SimClock()  # simulated time: the check runs faster than real time
        session = start_lockstep_arm(clock, config=config, specs=specs)
        arm, sleep = session.arm, clock.sleep
    else:
        arm = PowerCubeArm(config)
        arm.start()
    try:
        learned = check_directions(arm, model, guard, settings.map.signs, ask, print,
                                   step=args.step, speed=args.speed, sleep=sleep)
    finally:
        (session or arm).close()
    today = datetime.date.today().isoformat()
    if args.dry_run or (args.sim and args.urdf is None):
        print(f"signs {list(learned)} (not written: "
              + ("--dry-run)" if args.dry_run else "the simulated arm never changes the shipped "
                 "configuration; pass --urdf to a copy)"))
        return 0
    write_signs(Path(toml), learned, today)
    print(f"signs {list(learned)} written to {toml} (directions_checked = {today})")
    return 0
