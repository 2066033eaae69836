"""Every fault ends in a halted arm and a one-line reason (issue 7's fail-safe rules): a
stale or NaN master reading, a driver error, a blocked joint, missed deadlines, Ctrl-C."""

from __future__ import annotations

import time

import numpy as np
import pytest

from hardware.powercube import protocol as p
from modelctl.loop.session import SessionOptions, build_session
from modelctl.seams import DEADMAN, DeviceError, MasterState


class FaultyMaster:
    """A master that is fine for ``good`` s of loop time, then goes bad."""

    n_joints = 6

    def __init__(self, clock, good: float, fault: str) -> None:
        self.clock, self.good, self.fault = clock, good, fault
        self.state = MasterState(0.0, np.array([0.0, 0.5, 0.2, 0.0, 0.8, 0.0]), DEADMAN)
        self.t0 = None

    def read(self) -> MasterState:
        now = self.clock.now()
        self.t0 = now if self.t0 is None else self.t0
        s = self.state
        s.time = now
        s.joints[1] = 0.5 + 0.3 * np.sin(now - self.t0)      # the stylus moves up and down
        if now - self.t0 > self.good:
            if self.fault == "stale":
                s.time = now - 0.5
            elif self.fault == "nan":
                s.joints[1] = np.nan
            elif self.fault == "error":
                raise DeviceError("Phantom Omni 'Default Device': reading the device failed")
        return s

    def close(self) -> None:
        pass


def session(**kw):
    return build_session(SessionOptions(master="sim", run_dir=None, duration=20.0, **kw))


@pytest.mark.parametrize(("fault", "cause", "words"), [
    ("stale", "stale_master", "ms old"), ("nan", "bad_master", "finite")])
def test_bad_master_input_halts(fault, cause, words):
    with session() as s:
        s.loop.p.master = FaultyMaster(s.clock, 1.0, fault)
        summary = s.run()
        assert s.sim.sim.wait_for(lambda sim: sim.all_halted())
    assert summary["halt"]["cause"] == cause and words in summary["halt"]["message"]


def test_a_failing_master_halts_at_once_and_says_it_was_the_master():
    with session() as s:
        s.loop.p.master = FaultyMaster(s.clock, 1.0, "error")
        summary = s.run()
        assert s.sim.sim.wait_for(lambda sim: sim.all_halted())
    assert summary["halt"]["cause"] == "master_error"
    assert summary["halt"]["message"].startswith("master: Phantom Omni")
    assert summary["duration_s"] < 1.1
    assert 0.9 < summary["duration_s"] < 1.2
    assert "\n" not in summary["halt"]["message"]


def test_a_module_that_stops_answering_halts_the_arm():
    with session() as s:
        s.loop.p.master = FaultyMaster(s.clock, 100.0, "none")
        def fail(loop):
            if loop.t > 1.0:
                s.sim.sim.silence(3)
        s.loop.p.watchers = (fail,)
        summary = s.run()
        # every module that still listens was halted (the silent one hears nothing)
        assert s.sim.sim.wait_for(lambda sim: all(sim.snapshot(m).state & p.State.HALT
                                                  for m in (1, 2, 4, 5)))
    assert summary["halt"]["cause"] == "driver"
    assert "module 3" in summary["halt"]["message"]


def test_a_module_in_error_halts_the_arm():
    with session() as s:
        def fail(loop):
            if loop.t > 1.0 and not getattr(fail, "done", False):
                fail.done = True
                s.sim.sim.inject_error(2)
        s.loop.p.watchers = (fail,)
        summary = s.run()
    assert summary["halt"]["cause"] == "driver"


def test_a_blocked_joint_halts_on_the_tracking_error():
    with session() as s:
        s.loop.p.master = FaultyMaster(s.clock, 100.0, "none")
        sim = s.sim.sim

        def block(loop):
            # from 0.5 s the joint is held where it is (something is in its way) while the
            # master asks for motion
            if loop.t > 0.5:
                with sim._lock:
                    sim.modules[2].x = block.x
            else:
                block.x = sim.modules[2].x
        s.loop.p.watchers = (block,)
        summary = s.run()
    assert summary["halt"]["cause"] == "tracking"
    assert "joint2" in summary["halt"]["message"]


def test_missed_deadlines_halt_in_real_time():
    with session(realtime=True) as s:
        s.loop.p.watchers = (lambda loop: time.sleep(0.03) if loop.t > 0.3 else None,)
        summary = s.run()
    assert summary["halt"]["cause"] == "deadline"
    assert summary["deadline_misses"] >= 5


def test_a_stall_counts_the_periods_it_ran_past_and_is_not_made_up_by_a_burst():
    """One stall of 32 ms at 100 Hz misses 3 deadlines (no command went out in three
    periods) and the loop goes on at once; one of 62 ms misses 6 and halts then."""
    def stall(seconds: float):
        def watcher(loop) -> None:
            if loop.t > 0.3 and not watcher.done:
                watcher.done = True
                time.sleep(seconds)
        watcher.done = False
        return watcher

    opts = SessionOptions(master="sim", run_dir=None, duration=1.0, realtime=True)
    with build_session(opts) as s:
        s.loop.p.watchers = (stall(0.032),)
        summary = s.run()
    assert summary["halt"] is None, summary["halt"]
    assert 3 <= summary["deadline_misses"] <= 4, summary["deadline_misses"]   # 4: if loaded
    with build_session(opts) as s:
        s.loop.p.watchers = (stall(0.062),)
        summary = s.run()
    assert summary["halt"]["cause"] == "deadline"
    assert "6 missed deadlines in a row" in summary["halt"]["message"] or \
        "7 missed deadlines in a row" in summary["halt"]["message"]


def test_ctrl_c_halts():
    with session() as s:
        def interrupt(loop):
            if loop.t > 0.5:
                raise KeyboardInterrupt
        s.loop.p.watchers = (interrupt,)
        summary = s.run()
        assert s.sim.sim.wait_for(lambda sim: sim.all_halted())
    assert summary["halt"]["cause"] == "interrupted"
