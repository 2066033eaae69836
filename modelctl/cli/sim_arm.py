"""``modelctl sim-arm``: the simulated PowerCube arm, standalone on a python-can channel.

Without ``--demo`` it serves the simulated modules on ``--interface``/``--channel`` until
Ctrl-C or ``--duration``. To reach it from another process use ``--interface loopcan``
(a loopcan wire of this machine, every frame's bit time and the modules' 0.5 ms reply
latency modelled; then ``modelctl teleop --arm LOOPCAN:<channel>,1000``) or a SocketCAN/vcan
channel; the ``virtual`` interface is in-process only. With ``--demo`` it also runs the
driver against it in this process: thesis Appendix 1's synchronised move, a cyclic stream
and a cut.
"""

from __future__ import annotations

import argparse
import math
import time
from typing import Any


def register(subparsers: Any) -> None:
    parser = subparsers.add_parser(
        "sim-arm", help="run the simulated PowerCube arm on a python-can channel",
        description=__doc__.splitlines()[0])
    parser.add_argument("--interface", default="virtual",
                        help="python-can interface (virtual, socketcan, …); default virtual")
    parser.add_argument("--channel", default="modelctl-sim",
                        help="python-can channel, e.g. vcan0; default modelctl-sim")
    parser.add_argument("--bitrate", type=int, default=1000,
                        help="bit rate in kbit/s (125, 250, 500, 1000); default 1000")
    parser.add_argument("--joints", default="1,2,3,4,5",
                        help="comma-separated rotary module ids; default 1,2,3,4,5")
    parser.add_argument("--gripper", default="6", help="gripper module id or 'none'; default 6")
    parser.add_argument("--duration", type=float, default=None,
                        help="stop after this many seconds (default: until Ctrl-C)")
    parser.add_argument("--demo", action="store_true",
                        help="also drive it: Appendix 1 move, 2 s cyclic stream, a cut")
    parser.set_defaults(run=run)


def _ids(text: str) -> tuple[int, ...]:
    from hardware.powercube.errors import CommandError

    try:
        ids = tuple(int(part) for part in text.split(",") if part.strip())
    except ValueError:
        raise CommandError(f"--joints {text!r} is not a comma-separated list of module ids, "
                           "e.g. 1,2,3,4,5") from None
    if not ids or any(not 1 <= i <= 31 for i in ids):
        raise CommandError(f"--joints {text!r}: module ids must be 1…31")
    return ids


def _gripper(text: str) -> int | None:
    from hardware.powercube.errors import CommandError

    if text.lower() == "none":
        return None
    try:
        gid = int(text)
    except ValueError:
        raise CommandError(f"--gripper {text!r} is not a module id or 'none'") from None
    if not 1 <= gid <= 31:
        raise CommandError(f"--gripper {gid}: module ids must be 1…31")
    return gid


def run(args: argparse.Namespace) -> int:
    import numpy as np

    from hardware.powercube.arm import THESIS_JOINT_LIMITS, ArmConfig
    from hardware.powercube.driver import DriverOptions, Limits
    from hardware.powercube.errors import CommandError
    from hardware.powercube.initstring import bus_config
    from hardware.powercube.sim import SimulatedArm, start_simulated_arm, thesis_arm_specs

    joints = _ids(args.joints)
    gripper = _gripper(args.gripper)
    if gripper in joints:
        raise CommandError(f"--gripper {gripper} is also in --joints")
    if args.duration is not None and not (math.isfinite(args.duration) and args.duration >= 0):
        raise CommandError(f"--duration {args.duration} must be a non-negative number")
    bitrate = args.bitrate * 1000
    cfg = bus_config({"interface": args.interface, "channel": args.channel,
                      "bitrate": bitrate})
    specs = thesis_arm_specs(joints, gripper)
    if not args.demo and args.interface == "loopcan":
        return _serve_loopcan(args, specs, joints, gripper, bitrate)
    if not args.demo:
        sim = SimulatedArm(cfg, specs).start()
        print(f"simulated PowerCube arm: modules {list(joints)} + gripper {gripper} on "
              f"{args.interface} channel {args.channel!r} ({args.bitrate} kbit/s); "
              + ("Ctrl-C to stop" if args.duration is None else f"{args.duration:g} s"))
        try:
            end = None if args.duration is None else time.monotonic() + args.duration
            while end is None or time.monotonic() < end:
                time.sleep(0.05)
        finally:
            sim.stop()
        print(f"handled {sim.frames_handled} frames, sent {sim.replies_sent} replies")
        return 0
    limits = THESIS_JOINT_LIMITS if len(joints) == 5 else tuple(
        Limits(-1.9, 1.9, 0.4, 1.6) for _ in joints)
    config = ArmConfig(joint_ids=joints, gripper_id=gripper, joint_limits=limits,
                       options=DriverOptions(timeout=0.1))
    with start_simulated_arm(args.channel, interface=args.interface, config=config,
                             specs=specs, bitrate=bitrate) as session:
        arm = session.arm
        target = np.zeros(len(joints))
        target[0] = 3.14 / 6
        if len(joints) > 1:
            target[1] = 3.14 / 4
        t0 = time.monotonic()
        arm.move_joints(target)
        print(f"Appendix 1 move to {np.round(target, 4).tolist()} rad: "
              f"{time.monotonic() - t0:.2f} s, now at {np.round(arm.read().q, 4).tolist()}")
        dt, n = 0.01, 200
        start = arm.read().q
        t0 = time.monotonic()
        for k in range(n):
            q = start + 0.05 * np.sin(2 * np.pi * 0.5 * k * dt)
            state = arm.send(q, dt)
            time.sleep(max(0.0, t0 + (k + 1) * dt - time.monotonic()))
        print(f"cyclic stream: {n} cycles at {1 / dt:.0f} Hz, last ACK positions "
              f"{np.round(state.q, 4).tolist()}")
        if gripper is not None:
            arm.gripper.cut()
            print(f"cut: gripper closed to 1.0 mm and reopened to "
                  f"{arm.gripper.position() * 1e3:.1f} mm")
    return 0


def _serve_loopcan(args: argparse.Namespace, specs: Any, joints: tuple[int, ...],
                   gripper: int | None, bitrate: int) -> int:
    """The simulated modules on a loopcan wire of their own, in this process."""
    from hardware.powercube.errors import CommandError
    from hardware.powercube.sim.process import DEFAULT_LATENCY, wire_with_modules
    from hardware.priority import raise_priority

    try:
        wire = wire_with_modules(args.channel, specs, bitrate, DEFAULT_LATENCY)
    except (OSError, ValueError) as exc:
        raise CommandError(f"--channel {args.channel!r}: {exc}") from None
    print(f"simulated PowerCube arm: modules {list(joints)} + gripper {gripper} on loopcan "
          f"channel {args.channel!r} ({args.bitrate} kbit/s); drive it with modelctl teleop "
          f"--arm LOOPCAN:{args.channel},{args.bitrate}; "
          + ("Ctrl-C to stop" if args.duration is None else f"{args.duration:g} s"),
          flush=True)
    raise_priority("wire")   # it stands for hardware: as the session's own simulated arm
    end = None if args.duration is None else time.monotonic() + args.duration
    try:
        wire.serve(until=None if end is None else (lambda: time.monotonic() >= end))
    except KeyboardInterrupt:
        pass
    finally:
        wire.close()
    print(f"carried {wire.frames} frames")
    return 0
