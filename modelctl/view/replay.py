"""The replay of ``modelctl view RUN_DIR``: the live view's scene driven by a run folder.

A time slider, play / pause and speed, the verdict timeline (a plot of the guard's verdict
over the run) and buttons that jump to the previous / next rejected or held command, so a
held command can be found and looked at. The ghost arm is the command the guard judged
before the rate limit (the ``smoothed_q*`` columns) while engaged, the sent configuration
while the deadman is released. The controls act on this replay only: there is no loop.
"""

from __future__ import annotations

import threading
import time
from typing import Any

import numpy as np

from modelctl.errors import InputError
from modelctl.loop.teleop import RELEASED, STATUS_NAMES
from modelctl.model import RobotModel
from modelctl.scene.scene import Scene
from modelctl.view.frame import Layout, ViewState
from modelctl.view.record import RunRecord
from modelctl.view.scene import TRAIL_POINTS, ArmScene

SPEEDS = ("0.1", "0.25", "0.5", "1", "2", "4", "8")
#: pictures per second while playing
PLAY_HZ = 25.0


def verdict_level(status: np.ndarray) -> np.ndarray:
    """A number per verdict for the timeline: 0 released, 1 accepted, 2 projected,
    3 rejected, 4 held."""
    levels = []
    for name in STATUS_NAMES:
        if name == RELEASED:
            levels.append(0)
        elif name == "accepted":
            levels.append(1)
        elif name == "projected":
            levels.append(2)
        elif name.startswith("rejected"):
            levels.append(3)
        else:
            levels.append(4)
    return np.asarray(levels, dtype=float)[status]


def layout_for_record(record: RunRecord, model: RobotModel, scene: Scene) -> Layout:
    nv = record.group("measured_q").shape[1]
    if nv != model.nv:
        raise InputError(f"{record.folder}: the run has {nv} joints, the URDF {model.urdf.path} "
                         f"{model.nv}; give the run's --urdf")
    runs = sorted(n[len("station:"):] for n in record.rule_names if n.startswith("station:"))
    have = sorted(s.name for s in scene.stations)
    if runs != have:
        raise InputError(f"{record.folder}: the run's stations ({', '.join(runs) or 'none'}) "
                         f"are not the scene's ({', '.join(have) or 'none'}); give the run's "
                         "--scene (or --no-scene)")
    return Layout(nv=model.nv, rule_names=record.rule_names, n_stations=len(scene.stations),
                  n_wires=sum(len(s.wires) for s in scene.stations))


class Replay:
    """The replay controller: state at a time, the GUI, the player thread."""

    def __init__(self, arm_scene: ArmScene, record: RunRecord) -> None:
        self.scene = arm_scene
        self.record = record
        self.layout = arm_scene.layout
        self.state = ViewState(self.layout)
        r = record
        self._meas = r.group("measured_q")
        self._sent = r.group("sent_q")
        self._cmd = r.group("smoothed_q")
        self._tip = r.tip
        self._push = r.push
        self._margins = r.margins
        self._engaged = r.data["engaged"]
        self._level = verdict_level(r.status)
        stations = arm_scene.scene.stations
        cut_at = r.cut_times()
        self._cut_t = np.array([cut_at.get((w.station, w.index), np.inf)
                                for s in stations for w in s.wires])
        knocked = r.knock_times()
        self._knock_t = np.array([knocked.get(s.name, np.inf) for s in stations])
        self.spans = r.held_spans()
        self._lock = threading.Lock()
        self.playing = False
        self.speed = 1.0
        self.index = -1
        self._stop = threading.Event()
        self._player: threading.Thread | None = None
        self._build_gui()

    # -- the state at a cycle ---------------------------------------------------------
    def fill(self, k: int) -> ViewState:
        """The view state of cycle ``k``."""
        s, r = self.state, self.record
        t = float(r.t[k])
        engaged = self._engaged[k] > 0.5
        s.set(t, int(r.status[k]), engaged, k + 1)
        s.q_meas[:] = self._meas[k]
        s.q_ghost[:] = self._cmd[k] if engaged and self._cmd.shape[1] else self._sent[k]
        s.tip[:] = self._tip[k]
        s.push[:] = self._push[k]
        s.margins[:] = self._margins[k]
        s.standing[:] = self._knock_t > t
        s.cut[:] = self._cut_t <= t
        return s

    def show(self, t: float, force: bool = False) -> int:
        """Draw the run at time ``t`` (s); returns the cycle shown."""
        k = self.record.index_at(t)
        with self._lock:
            if k == self.index and not force:
                return k
            jumped = k < self.index or k > self.index + 50
            self.index = k
            if jumped or force:
                lo = max(0, k - TRAIL_POINTS * 5)
                self.scene.reset_trail(self._tip[lo:k:5])
            self.scene.show(self.fill(k))
            self._marker(k)
        return k

    # -- the GUI ----------------------------------------------------------------------
    def _build_gui(self) -> None:
        gui = self.scene.server.gui
        r = self.record
        t_end = float(r.t[-1])
        self.controls = self.scene.controls
        with gui.add_folder("Replay"):
            self.slider = gui.add_slider("time (s)", 0.0, max(t_end, 1e-3),
                                         step=max(t_end / 2000.0, 1e-3), initial_value=0.0)
            self.slider.on_update(lambda _e: self._from_slider())
            self.play_button = gui.add_button("play")
            self.play_button.on_click(lambda _e: self.toggle())
            self.speed_box = gui.add_dropdown("speed", SPEEDS, initial_value="1")
            self.speed_box.on_update(lambda _e: self._set_speed())
            prev_b = gui.add_button("previous held / rejected")
            prev_b.on_click(lambda _e: self.jump(-1))
            next_b = gui.add_button("next held / rejected")
            next_b.on_click(lambda _e: self.jump(+1))
            self.controls += [("slider", "time (s)"), ("button", "play"),
                              ("dropdown", "speed"), ("button", "previous held / rejected"),
                              ("button", "next held / rejected")]
        with gui.add_folder("Verdict timeline"):
            self._plot(gui, t_end)
            n_bad = len(self.spans)
            listing = "; ".join(f"{a:.2f}–{b:.2f} s {name}" for a, b, name in self.spans[:8])
            more = f" (and {n_bad - 8} more)" if n_bad > 8 else ""
            gui.add_markdown(f"**{n_bad} intervals rejected or held**{': ' if n_bad else ''}"
                             f"{listing}{more}")
        self.position = gui.add_markdown("")

    def _plot(self, gui: Any, t_end: float) -> None:
        from viser import uplot

        t = self.record.t
        step = max(1, len(t) // 2000)
        self._plot_t = t[::step].copy()
        self._plot_level = self._level[::step].copy()
        self._plot_marker = np.full(len(self._plot_t), np.nan)
        self.timeline = gui.add_uplot(
            data=(self._plot_t, self._plot_level, self._plot_marker),
            series=(uplot.Series(label="t (s)"),
                    uplot.Series(label="verdict (0 released, 1 accepted, 2 projected, "
                                 "3 rejected, 4 held)", stroke="#d04000", width=1.5),
                    uplot.Series(label="now", stroke="#2060ff", width=3)),
            scales={"x": uplot.Scale(time=False, auto=False, range=(0.0, max(t_end, 1e-3))),
                    "y": uplot.Scale(auto=False, range=(-0.2, 4.2))},
            aspect=2.5)

    def _marker(self, k: int) -> None:
        j = min(int(np.searchsorted(self._plot_t, self.record.t[k])), len(self._plot_t) - 1)
        self._plot_marker[:] = np.nan
        lo, hi = max(j - 1, 0), min(j + 2, len(self._plot_t))
        self._plot_marker[lo:hi] = self._plot_level[lo:hi]
        self.timeline.data = (self._plot_t, self._plot_level, self._plot_marker.copy())
        spans = [s for s in self.spans if s[0] <= self.record.t[k] <= s[1]]
        where = f" (in a {spans[0][2]} interval)" if spans else ""
        self.position.content = (f"cycle {k + 1} of {self.record.cycles}, "
                                 f"{STATUS_NAMES[self.record.status[k]]}{where}")

    def _from_slider(self) -> None:
        self.show(float(self.slider.value))

    def _set_speed(self) -> None:
        self.speed = float(self.speed_box.value)

    def toggle(self) -> None:
        """Play or pause."""
        self.playing = not self.playing
        self.play_button.label = "pause" if self.playing else "play"
        if self.playing and (self._player is None or not self._player.is_alive()):
            if float(self.slider.value) >= float(self.record.t[-1]):
                self.slider.value = 0.0
            self._player = threading.Thread(target=self._play, name="replay", daemon=True)
            self._player.start()

    def jump(self, direction: int) -> float | None:
        """Move to the start of the previous (-1) / next (+1) rejected or held interval."""
        now = float(self.slider.value)
        starts = [a for a, _b, _n in self.spans]
        if direction > 0:
            later = [a for a in starts if a > now + 1e-9]
            target = later[0] if later else None
        else:
            earlier = [a for a in starts if a < now - 1e-9]
            target = earlier[-1] if earlier else None
        if target is not None:
            self.playing = False
            self.play_button.label = "play"
            self.slider.value = target
            self.show(target)
        return target

    def _play(self) -> None:
        period = 1.0 / PLAY_HZ
        last = time.perf_counter()
        end = float(self.record.t[-1])
        while self.playing and not self._stop.is_set():
            time.sleep(period)
            now = time.perf_counter()
            t = min(float(self.slider.value) + (now - last) * self.speed, end)
            last = now
            self.slider.value = t
            self.show(t)
            if t >= end:
                self.playing = False
                self.play_button.label = "play"

    def close(self) -> None:
        self._stop.set()
        self.playing = False
        if self._player is not None:
            self._player.join(2.0)
