"""The live view of ``modelctl teleop --view``: a watcher in the loop and a view process.

The loop's side, :class:`LiveFeed`, is one of ``LoopParts.watchers``: after a cycle it
copies the few arrays the view needs (measured and commanded configuration, tip, verdict,
margins, stations standing, wires cut) into a preallocated vector and publishes it in a
one-slot shared-memory :class:`~modelctl.view.mailbox.Mailbox` (latest wins, nothing
waits), at most :data:`PUBLISH_HZ` times per second of wall time.

The view runs in its own process (spawned, at a lower scheduling priority), so it never
competes with the loop for the interpreter: it builds the model and the scene from the
same files, serves the page (viser) and draws the latest state at :data:`DRAW_HZ`. It has
no way back: the mailbox is the only thing it shares with the loop, and it only reads it.
"""

from __future__ import annotations

import contextlib
import math
import multiprocessing as mp
import os
import sys
import time
from dataclasses import dataclass
from pathlib import Path
from typing import IO, Any

from modelctl.errors import ModelctlError
from modelctl.loop.teleop import STATUS_NAMES
from modelctl.view.frame import Layout, ViewState
from modelctl.view.mailbox import Mailbox
from modelctl.view.server import DEFAULT_HOST, DEFAULT_PORT, check_address

#: states published per second of wall time, at most (the rest are dropped)
PUBLISH_HZ = 60.0
#: pictures drawn per second, at most
DRAW_HZ = 30.0
#: how long the view process may take to start (imports, model, first scene), s
START_TIMEOUT = 120.0

_CODE = {name: k for k, name in enumerate(STATUS_NAMES)}


def layout_for(loop: Any) -> Layout:
    task = loop.p.task
    stations = task.scene.stations if task is not None else ()
    return Layout(nv=loop.nv, rule_names=tuple(loop.p.guard.verdict.rule_names),
                  n_stations=len(stations), n_wires=sum(len(s.wires) for s in stations))


class LiveFeed:
    """The watcher: ``feed(loop)`` publishes the loop's state; never blocks."""

    def __init__(self, layout: Layout, mailbox: Mailbox, wire_index: dict[tuple[str, int], int],
                 publish_hz: float = PUBLISH_HZ) -> None:
        self.layout = layout
        self.mailbox = mailbox
        self.state = ViewState(layout)
        self._wire_index = wire_index
        self._events_seen = 0
        self._every = 1.0 / publish_hz if publish_hz > 0 else 0.0
        self._next = 0.0
        self.calls = 0

    def __call__(self, loop: Any) -> None:
        self.calls += 1
        now = time.perf_counter()
        if now < self._next:
            return
        self._next = now + self._every
        self.publish(loop)

    def publish(self, loop: Any) -> None:
        """Copy the loop's state into the mailbox (also called once at the end)."""
        s = self.state
        s.set(loop.t, _CODE[loop.status], loop.engaged, loop.cycles)
        s.q_meas[:] = loop.q_meas
        s.q_ghost[:] = loop.q_cmd if loop.engaged else loop.q_sent
        s.tip[:] = loop.tip
        s.push[:] = loop.push
        if loop.engaged:
            s.margins[:] = loop.p.guard.verdict.margins
        else:
            s.margins[:] = math.nan
        task = loop.p.task
        if task is not None:
            s.standing[:] = task.standing
            if len(task.events) != self._events_seen:       # a cut: rare
                self._events_seen = len(task.events)
                for key in task.cut_wires:
                    s.cut[self._wire_index[key]] = 1.0
        self.mailbox.write(s.data)


@dataclass(frozen=True)
class ViewSpec:
    """What the view process needs to build the scene itself (files, not objects)."""

    urdf: str
    scene: str | None
    layout: Layout
    mailbox: str
    host: str
    port: int


class LiveView:
    """The running view process and the feed to put into the loop's watchers."""

    def __init__(self, feed: LiveFeed, process: Any, conn: Any, url: str) -> None:
        self.feed = feed
        self.process = process
        self._conn = conn
        self.url = url

    @classmethod
    def start(cls, session: Any, host: str = DEFAULT_HOST, port: int = DEFAULT_PORT,
              stream: IO[str] | None = sys.stderr) -> LiveView:
        """Start the view of ``session`` (a built :class:`~modelctl.loop.session.Session`)
        and wait until its page is served."""
        check_address(host, port, stream)
        loop = session.loop
        layout = layout_for(loop)
        scene = session.scene
        wire_index = {(w.station, w.index): k for k, w in
                      enumerate(w for s in scene.stations for w in s.wires)}
        mailbox = Mailbox(layout.size, create=True)
        feed = LiveFeed(layout, mailbox, wire_index)
        feed.publish(loop)
        spec = ViewSpec(str(session.model.urdf.path),
                        str(scene.path) if scene.path is not None and scene.stations else None,
                        layout, mailbox.name, host, port)
        ctx = mp.get_context("spawn")
        parent, child = ctx.Pipe()
        process = ctx.Process(target=serve, args=(spec, child), name="modelctl-view",
                              daemon=True)
        process.start()
        child.close()
        try:
            if not parent.poll(START_TIMEOUT):
                raise ModelctlError(f"the view did not start in {START_TIMEOUT:.0f} s")
            kind, text = parent.recv()
        except (EOFError, OSError):
            kind, text = "error", "the view process ended before serving the page"
        except BaseException:
            _stop(process, parent)
            mailbox.close()
            raise
        if kind != "ok":
            _stop(process, parent)
            mailbox.close()
            raise ModelctlError(f"the view could not start: {text}")
        return cls(feed, process, parent, text)

    def close(self) -> None:
        """Stop the view process and free the mailbox."""
        _stop(self.process, self._conn)
        self.feed.mailbox.close()

    def __enter__(self) -> LiveView:
        return self

    def __exit__(self, *exc: object) -> None:
        self.close()


def _stop(process: Any, conn: Any) -> None:
    with contextlib.suppress(Exception):
        conn.send("stop")
    process.join(5.0)
    if process.is_alive():
        process.terminate()
        process.join(5.0)
    with contextlib.suppress(Exception):
        conn.close()


def serve(spec: ViewSpec, conn: Any) -> None:
    """The view process: build the scene from the files, serve it, draw the latest state
    until told to stop or the loop's process is gone."""
    with contextlib.suppress(OSError):
        os.nice(10)
    parent = os.getppid()
    try:
        from modelctl.config import load_config
        from modelctl.model import RobotModel
        from modelctl.scene.scene import Scene
        from modelctl.view.scene import ArmScene
        from modelctl.view.server import start_server, stop_server

        model = RobotModel.from_urdf(spec.urdf)
        config = load_config(model.urdf.path)
        table = config.safety.table if config.safety is not None else None
        scene = (Scene.load(Path(spec.scene), table.height if table is not None else 0.0)
                 if spec.scene is not None else Scene.empty())
        server = start_server(spec.host, spec.port)
        arm_scene = ArmScene(server, model, config, scene, spec.layout)
        mailbox = Mailbox(spec.layout.size, name=spec.mailbox)
    except Exception as exc:
        conn.send(("error", f"{type(exc).__name__}: {exc}"))
        return
    state = ViewState(spec.layout)
    host = f"[{spec.host}]" if ":" in spec.host else spec.host
    conn.send(("ok", f"http://{host}:{spec.port}/"))
    last = -1
    period = 1.0 / DRAW_HZ
    try:
        while os.getppid() == parent:
            if conn.poll(period):
                break
            seq = mailbox.read(state.data)
            if seq > 0 and seq != last:
                last = seq
                arm_scene.show(state)
    except (EOFError, OSError, KeyboardInterrupt):
        pass
    finally:
        mailbox.close()
        stop_server(server)
