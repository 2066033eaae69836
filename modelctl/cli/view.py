"""``modelctl view RUN_DIR``: replay a run folder in the browser (read-only 3D view).

The scene of ``modelctl teleop --view`` driven by the run's log: the arm, the command as a
ghost, the sphere model, the stations, the tip's trail and the guard's picture, with a time
slider, play / pause, speed and the verdict timeline. Serves until Ctrl-C (or ``--for S``).
"""

from __future__ import annotations

import argparse
import sys
import time
from pathlib import Path

from modelctl.cli._common import add_urdf_argument, finite_float
from modelctl.resources import ARM_URDF
from modelctl.view.server import DEFAULT_HOST, DEFAULT_PORT


def register(sub: argparse._SubParsersAction) -> None:
    p = sub.add_parser("view", help="replay a run folder in the browser (3D, read-only)",
                       description=__doc__)
    p.add_argument("run_dir", type=Path, metavar="RUN_DIR",
                   help="a run folder written by 'modelctl teleop' (runs/<date>-...)")
    add_urdf_argument(p, ARM_URDF)
    p.add_argument("--scene", type=Path, default=None, metavar="PATH",
                   help="scene file of the run (default: <urdf stem>.scene.toml beside the URDF)")
    p.add_argument("--no-scene", action="store_true", help="the run had no stations")
    p.add_argument("--host", default=DEFAULT_HOST, metavar="ADDR",
                   help=f"address to listen on (default {DEFAULT_HOST}; any other lets "
                   "anyone on that network watch)")
    p.add_argument("--port", type=int, default=DEFAULT_PORT, metavar="N",
                   help=f"port (default {DEFAULT_PORT})")
    p.add_argument("--at", type=finite_float, default=None, metavar="T",
                   help="start at T s of the run (default: the first held command, else 0)")
    p.add_argument("--for", dest="serve_for", type=finite_float, default=None, metavar="S",
                   help="stop after S s of wall time (default: until Ctrl-C)")
    p.set_defaults(run=run)


def run(args: argparse.Namespace) -> int:
    from modelctl.config import load_config
    from modelctl.model import RobotModel
    from modelctl.resources import shipped_urdf
    from modelctl.scene.scene import Scene, scene_path_for
    from modelctl.view.record import RunRecord
    from modelctl.view.replay import Replay, layout_for_record
    from modelctl.view.scene import ArmScene
    from modelctl.view.server import check_address, start_server, stop_server

    record = RunRecord.load(args.run_dir)
    model = RobotModel.from_urdf(args.urdf or shipped_urdf(ARM_URDF))
    config = load_config(model.urdf.path)
    table = config.safety.table if config.safety is not None else None
    if args.no_scene:
        scene = Scene.empty()
    else:
        path = args.scene or scene_path_for(model.urdf.path)
        scene = (Scene.load(path, table.height if table is not None else 0.0)
                 if args.scene is not None or path.exists() else Scene.empty())
    layout = layout_for_record(record, model, scene)
    check_address(args.host, args.port)
    server = start_server(args.host, args.port)
    replay = None
    try:
        arm_scene = ArmScene(server, model, config, scene, layout)
        replay = Replay(arm_scene, record)
        start = args.at
        if start is None:
            start = replay.spans[0][0] if replay.spans else 0.0
        replay.slider.value = min(max(start, 0.0), float(record.t[-1]))
        replay.show(float(replay.slider.value), force=True)
        host = f"[{args.host}]" if ":" in args.host else args.host
        print(f"modelctl view: {record.folder} ({record.cycles} cycles, "
              f"{len(replay.spans)} intervals held or rejected) at "
              f"http://{host}:{args.port}/ (Ctrl-C to stop)", flush=True)
        deadline = None if args.serve_for is None else time.monotonic() + args.serve_for
        while deadline is None or time.monotonic() < deadline:
            time.sleep(0.2)
    except KeyboardInterrupt:
        print("modelctl view: stopped", file=sys.stderr)
    finally:
        if replay is not None:
            replay.close()
        stop_server(server)
    return 0
