"""The lockstep wire: the simulated modules answer each frame as it is sent, on simulated
time; the driver's timeouts and the modules' dynamics take the same clock."""

from __future__ import annotations

import time

import numpy as np
import pytest

from hardware.powercube import protocol as p
from hardware.powercube.arm import ArmConfig
from hardware.powercube.errors import ReplyTimeout
from hardware.powercube.options import DriverOptions
from hardware.powercube.sim import start_lockstep_arm
from modelctl.clock import SimClock


def _session(timeout: float = 1.0, clock: SimClock | None = None):
    clock = clock or SimClock()
    config = ArmConfig(options=DriverOptions(timeout=timeout))
    return clock, start_lockstep_arm(clock, config=config)


def _stream(session, clock: SimClock, n: int, step: float = 0.002) -> list[tuple]:
    arm = session.arm
    q = np.array(arm.read().q)
    seen = []
    for _ in range(n):
        q[0] += step
        state = arm.send(q, 0.01)
        seen.append((clock.now(), *state.q))
        clock.sleep(0.01)
    return seen


def test_the_arm_follows_the_stream_on_simulated_time() -> None:
    clock, s = _session()
    with s:
        t0 = time.perf_counter()
        _stream(s, clock, 200)
        wall = time.perf_counter() - t0
        snap = s.sim.snapshot(1)
    # 2 s of simulated motion; the module is one buffered step (<= 2 cycles) behind
    assert snap.position == pytest.approx(0.4, abs=2 * 0.002 + 1e-6)
    assert wall < 2.0  # faster than real time even on a slow machine


def test_same_inputs_same_run_frame_for_frame() -> None:
    runs = []
    for _ in range(2):
        clock, s = _session()
        with s:
            states = _stream(s, clock, 50)
            frames = list(s.sim.received)
        runs.append((states, frames))
    assert runs[0] == runs[1]


def test_every_handle_sees_every_frame_of_the_others() -> None:
    clock, s = _session()
    with s:
        tap = s.open_bus()
        _stream(s, clock, 3)
        got = []
        while (m := tap.recv(0.0)) is not None:
            got.append((m.arbitration_id, bytes(m.data[:2])))
    steps = [g for g in got if g[0] == p.ID_PUT + 1 and g[1] == b"\x0b\x10"]
    acks = [g for g in got if g[0] == p.ID_ACK + 1 and g[1] == b"\x0b\x10"]
    starts = [g for g in got if g[0] == p.ID_ALL]
    assert len(steps) == len(acks) == 3
    assert len(starts) >= 3


def test_a_missing_reply_costs_simulated_time_not_wall_time() -> None:
    clock, s = _session(timeout=0.5)
    with s:
        s.sim.silence(3)
        t_sim, t_wall = clock.now(), time.perf_counter()
        with pytest.raises(ReplyTimeout):
            s.arm.read()
        # one timeout, the resynchronising marker's timeout: 2 × 0.5 s of simulated time
        assert clock.now() - t_sim == pytest.approx(1.0, abs=1e-6)
        assert time.perf_counter() - t_wall < 1.0
        assert s.sim.all_halted()  # the driver halted the arm on the timeout


def test_a_late_reply_arrives_when_the_simulated_clock_reaches_it() -> None:
    clock, s = _session(timeout=0.5)
    with s:
        s.sim.delay_replies(2, 0.2, count=1)
        t_sim = clock.now()
        state = s.arm.read()          # module 2's reply comes 0.2 s late, within the timeout
        assert clock.now() - t_sim == pytest.approx(0.2, abs=1e-9)
        assert np.isfinite(state.q).all()
