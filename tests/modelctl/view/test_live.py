"""The live view: the watcher publishes the loop's state (and only reads the loop), the view
process serves the page on loopback, and nothing flows back from it."""

from __future__ import annotations

import dataclasses
import math
import time
import urllib.request

import numpy as np
import pytest

from modelctl.loop.session import SessionOptions, build_session
from modelctl.loop.teleop import STATUS_NAMES
from modelctl.view.frame import Layout, ViewState
from modelctl.view.live import LiveFeed, LiveView, ViewSpec, layout_for
from modelctl.view.mailbox import Mailbox
from tests.modelctl.conftest import free_port, listening_addresses


def _session(duration: float = 1.0):
    return build_session(SessionOptions(duration=duration, run_dir=None))


def test_the_feed_publishes_what_the_loop_did() -> None:
    with _session() as session:
        loop = session.loop
        layout = layout_for(loop)
        assert layout.nv == 5 and layout.n_stations == 3 and layout.n_wires == 15
        box = Mailbox(layout.size, create=True)
        try:
            index = {(w.station, w.index): k for k, w in
                     enumerate(w for s in session.scene.stations for w in s.wires)}
            feed = LiveFeed(layout, box, index, publish_hz=0.0)     # every cycle
            seen: list[float] = []
            loop.p.watchers = (feed, lambda lp: seen.append(lp.t))
            summary = session.run()
            assert feed.calls == summary["cycles"] == box.writes
            got = ViewState(layout)
            assert box.read(got.data) == 2 * box.writes
            assert got.cycles == loop.cycles
            assert got.t == pytest.approx(seen[-1])
            assert got.status == loop.status
            np.testing.assert_array_equal(got.q_meas, loop.q_meas)
            np.testing.assert_array_equal(got.tip, loop.tip)
            ghost = loop.q_cmd if loop.engaged else loop.q_sent
            np.testing.assert_array_equal(got.q_ghost, ghost)
            assert got.standing.tolist() == [1.0, 1.0, 1.0]
            # a cut wire appears in the feed (the task's own record of it)
            task = session.task
            w = session.scene.stations[1].red_wire
            task.cut(loop.t, w.midpoint)
            feed.publish(loop)
            box.read(got.data)
            assert got.cut[index[(w.station, w.index)]] == 1.0
            assert got.cut.sum() == 1.0
        finally:
            box.close()


def test_the_feed_drops_states_rather_than_publishing_every_cycle() -> None:
    layout = Layout(2, ("a",), 0, 0)
    box = Mailbox(layout.size, create=True)
    try:
        feed = LiveFeed(layout, box, {}, publish_hz=10.0)

        class FakeLoop:        # the attributes a watcher reads (modelctl/loop/teleop.py)
            t, status, engaged, cycles = 0.0, STATUS_NAMES[0], True, 0
            q_meas = q_cmd = q_sent = np.zeros(2)
            tip = push = np.zeros(3)

            class p:  # noqa: N801
                task = None

                class guard:  # noqa: N801
                    class verdict:  # noqa: N801
                        margins = np.zeros(1)

        for _ in range(1000):
            feed(FakeLoop)
        assert feed.calls == 1000
        assert 1 <= box.writes <= 3            # 10 per second of wall time
    finally:
        box.close()


def test_the_view_process_gets_files_and_numbers_only() -> None:
    # nothing of the loop crosses into the view process: it is spawned with this spec
    for f in dataclasses.fields(ViewSpec):
        assert f.type in ("str", "str | None", "int", "Layout"), f
    for f in dataclasses.fields(Layout):
        assert f.type in ("int", "tuple[str, ...]"), f


def test_live_view_serves_on_loopback_and_shows_the_session() -> None:
    port = free_port()
    with _session(0.5) as session:
        t0 = time.perf_counter()
        with LiveView.start(session, port=port, stream=None) as view:
            started = time.perf_counter() - t0
            assert view.url == f"http://127.0.0.1:{port}/"
            assert listening_addresses(port) == {"127.0.0.1"}
            page = urllib.request.urlopen(view.url, timeout=10).read().decode()
            assert "<html" in page.lower()
            session.loop.p.watchers = (view.feed,)
            summary = session.run()
            assert view.feed.mailbox.writes >= 1
            assert view.process.is_alive()
        assert not view.process.is_alive()
        assert summary["halt"] is None
        assert math.isfinite(started)
