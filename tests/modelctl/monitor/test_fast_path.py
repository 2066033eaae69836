"""The monitor's fast path (commands certified by the reach bound, no coal) against checks
that share none of it.

The checker is the exact judge with every pair evaluated (``Judge(cull=False)``) on every
commanded configuration and on sampled points of the motion between consecutive judged
commands (one joint moves per step frame: the straight segment). Streams of driver cycles
without SYNC_MOTION (5 step frames + 5 ACKs + 0F, each step frame a command) start near the
table, the two station boxes of ``bench_monitor`` and a folded self-contact, move every
joint by random steps (reversing, jumping, leaving joints out of a cycle) and are fed to a
monitor with the fast path and one without (``fast_path=False``). The fast one never accepts
a command or a motion the checker calls unsafe, and flags every command the other flags
whose configuration the checker calls unsafe.
"""

from __future__ import annotations

import math
import struct
from collections.abc import Iterator, Sequence

import can
import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from hardware.jointmap import JointMap
from hardware.powercube import protocol as p
from modelctl.model import RobotModel
from modelctl.monitor import BusMonitor, Judge
from modelctl.monitor.collision import CollisionScene
from modelctl.scene.obstacle import Box

IDS = (1, 2, 3, 4, 5)
#: configurations a few mm from a station (A: 0.4 mm, B: 7.6 mm), the table (3.0 mm) and the
#: base (self, 4.0 mm; table 5.7 mm), and one well clear
BASES = {
    "station A": (0.26, -0.65, 0.69, 0.75, -0.28),
    "station B": (-0.39, -0.68, 0.72, 0.35, 0.35),
    "table": (0.15, -0.35, 0.46, 0.63, 0.17),
    "self": (0.0, -1.658, 1.716, 1.658, 0.0),
    "clear": (0.0, -0.5, 0.5, 0.5, 0.0),
}
MAP = JointMap([1, -1, 1, -1, 1], [0.1, -0.2, 0.05, 0.3, -0.1])
#: coal's separation of one pair at one placement differs by up to 2e-6 m between calls (GJK
#: warm-starts from the previous call; its penetration depths by much more): the checker
#: calls a configuration touching below -EPS, free above EPS, and leaves the band between
#: to either verdict
EPS = 1e-5


def _stations() -> list[Box]:
    out = []
    for name, xyz in (("station A", (0.45, 0.25, 0.10)), ("station B", (0.45, -0.25, 0.10))):
        pose = np.eye(4)
        pose[:3, 3] = xyz
        out.append(Box(name, pose, np.array([0.12, 0.12, 0.20])))
    return out


STATIONS = _stations()


@pytest.fixture(scope="module")
def exact(arm: RobotModel) -> Judge:
    return Judge(arm, table_height=0.0, obstacles=STATIONS, cull=False)


@pytest.fixture(scope="module")
def bus() -> Iterator[can.BusABC]:
    b = can.Bus(interface="virtual", channel="fast-path-tests")
    yield b
    b.shutdown()


class _Clock:
    """Simulated bus time (s from 0)."""

    def __init__(self) -> None:
        self.t = 0.0

    def __call__(self) -> float:
        return self.t


def _monitor(arm: RobotModel, bus: can.BusABC, clock: _Clock, *, fast: bool,
             joint_map: JointMap | None = None,
             obstacles: Sequence[Box] = STATIONS) -> BusMonitor:
    return BusMonitor(bus, arm, joint_ids=IDS, table_height=0.0, obstacles=obstacles,
                      halt_on_violation=False, fast_path=fast, clock=clock,
                      joint_map=joint_map)


def _frame(frame: tuple[int, bytes], t: float) -> can.Message:
    return can.Message(arbitration_id=frame[0], data=frame[1], is_extended_id=False,
                       timestamp=t)


class _Stream:
    """Driver cycles without SYNC_MOTION fed frame by frame to monitors on its simulated
    clock, one per entry of ``fast`` (their ``fast_path``); keeps, per command, the
    configuration the frames command (model values, from the float32 on the wire), the
    previous one, the step time and which monitors flagged it."""

    def __init__(self, arm: RobotModel, bus: can.BusABC, fast: Sequence[bool], *,
                 joint_map: JointMap | None = None,
                 obstacles: Sequence[Box] = STATIONS) -> None:
        self.clock = _Clock()
        self.monitors = [_monitor(arm, bus, self.clock, fast=f, joint_map=joint_map,
                                  obstacles=obstacles) for f in fast]
        self.map = joint_map
        self.module = np.zeros(len(IDS))  # what the bus commanded (module units, float32)
        self.known = [False] * len(IDS)
        #: per command: (configuration, previous configuration or None, joint, step time,
        #: flagged per monitor)
        self.commands: list[tuple[np.ndarray, np.ndarray | None, int, float, list[bool]]] = []
        self._last: np.ndarray | None = None
        for j in IDS:  # SYNC_MOTION off, as the driver writes it at start (issue 14)
            self._send(p.encode_set_param(j, p.Param.ACT_CONFIG, 0))

    def _send(self, frame: tuple[int, bytes]) -> list[bool]:
        before = [m.unsafe_commands for m in self.monitors]
        for m in self.monitors:
            m.handle(_frame(frame, self.clock.t))
        return [m.unsafe_commands > b for m, b in zip(self.monitors, before, strict=True)]

    def model(self) -> np.ndarray:
        return self.map.to_model(self.module) if self.map is not None else self.module.copy()

    def cycle(self, q: np.ndarray, joints: Sequence[int], step_time: float) -> None:
        """Step frames for ``joints`` (0-based, in that order) towards model values ``q``,
        then their ACKs and the start broadcast; 10 ms of bus time."""
        target = self.map.to_module(q) if self.map is not None else q
        before = self.module.copy()
        for i in joints:
            self.module[i] = float(np.float32(target[i]))
            self.known[i] = True
            flagged = self._send(p.encode_move_step(IDS[i], float(target[i]), step_time,
                                                    extended=True))
            if all(self.known):
                now = self.model()
                self.commands.append((now, self._last, i, step_time, flagged))
                self._last = now
        for i in joints:
            ack = bytes((0x0B, p.Motion.FSTEP_EXT)) + struct.pack("<fBB", before[i], 0x10, 0)
            self._send((p.ID_ACK + IDS[i], ack))
        self._send(p.encode_start_motion_all())
        self.clock.t += 0.01


def _closest(judge: Judge, q: np.ndarray) -> float:
    r = judge.judge(q)
    return min(r.table_clearance, r.obstacle_distance, r.self_distance)


def _not_touching(judge: Judge, q: np.ndarray) -> bool:
    return _closest(judge, q) > -EPS


def _rules_broken(judge: Judge, arm: RobotModel, q: np.ndarray, prev: np.ndarray | None,
                  joint: int, step_time: float) -> bool:
    """The checker: the configuration touches, or breaks a limit or its joint's speed."""
    speed = np.full(arm.nv, np.nan)
    if prev is not None:
        speed[joint] = abs(q[joint] - prev[joint]) / step_time
    r = judge.judge(q, speed)
    touching = min(r.table_clearance, r.obstacle_distance, r.self_distance) <= -EPS
    return touching or any("outside its limits" in w or "commanded at" in w
                           for w in r.reasons)


_steps = st.one_of(st.floats(-0.008, 0.008), st.floats(-0.05, 0.05))
_cycles = st.lists(
    st.tuples(st.lists(_steps, min_size=5, max_size=5),
              st.one_of(st.permutations(range(5)),
                        st.lists(st.integers(0, 4), min_size=1, max_size=5, unique=True)),
              st.sampled_from([0.01, 0.02, 0.05])),
    min_size=1, max_size=6)


@settings(max_examples=100)
@given(base=st.sampled_from(sorted(BASES)), cycles=_cycles, mapped=st.booleans())
def test_the_fast_path_never_accepts_what_the_exact_checker_refuses(
        arm: RobotModel, exact: Judge, bus: can.BusABC, base: str,
        cycles: list[tuple[list[float], list[int], float]], mapped: bool) -> None:
    stream = _Stream(arm, bus, (True, False), joint_map=MAP if mapped else None)
    fast, slow = stream.monitors
    q = np.array(BASES[base])
    stream.cycle(q, range(5), 0.02)
    for steps, joints, step_time in cycles:
        q = q + np.array(steps)
        stream.cycle(q, joints, step_time)
    flagged_fast = [f[0] for *_, f in stream.commands]
    for k, (c, prev, joint, step_time, (by_fast, by_slow)) in enumerate(stream.commands):
        broken = _rules_broken(exact, arm, c, prev, joint, step_time)
        if broken:
            # what the exact checker refuses, the fast path refuses (the old path too)
            assert by_fast and by_slow, (k, c)
        if by_fast:
            continue
        # accepted (also where the old path refused a motion that only its conservative
        # advancement's resolution could not clear): the configuration and the motion to it
        # are free
        assert _not_touching(exact, c), (k, c)
        if prev is not None and not (k > 0 and flagged_fast[k - 1]):
            for s in (0.2, 0.4, 0.6, 0.8):
                assert _not_touching(exact, prev + s * (c - prev)), (k, s, prev, c)
    assert fast.commands_judged == slow.commands_judged == len(stream.commands)
    assert fast.exact_evaluations + fast.certified_by_bound == fast.commands_judged
    assert slow.exact_evaluations == slow.commands_judged and slow.certified_by_bound == 0


@pytest.mark.parametrize("with_stations", [True, False])
def test_one_exact_evaluation_per_cycle_and_what_the_minima_mean(
        arm: RobotModel, bus: can.BusABC, with_stations: bool) -> None:
    obstacles = STATIONS if with_stations else []
    exact = Judge(arm, table_height=0.0, obstacles=obstacles, cull=False)
    stream = _Stream(arm, bus, (True,), obstacles=obstacles)
    mon = stream.monitors[0]
    q0 = np.array(BASES["clear"])
    n = 30
    for k in range(n):
        stream.cycle(q0 + 0.003 * k * np.array([1.0, -1.0, 1.0, 1.0, -1.0]), range(5), 0.02)
    s = mon.summary()
    # the first cycle completes the configuration at its 5th frame; then 5 commands a cycle,
    # the first 4 certified by the bound, the 5th (every joint new) evaluated with coal
    assert s["commands_judged"] == 1 + 5 * (n - 1) and s["unsafe_commands"] == 0
    assert s["exact_evaluations"] == n and s["certified_by_bound"] == 4 * (n - 1)
    assert s["sweep_evaluations"] == 0
    rows = []
    for c, *_ in stream.commands:
        r = exact.judge(c)
        rows.append((r.table_clearance, r.obstacle_distance, r.self_distance))
    minima = np.array(rows)
    ends = minima[0::5]  # the exactly evaluated commands: each cycle's last
    for c, key in enumerate(("table_clearance", "obstacle_distance", "self_distance")):
        m, bound = s[f"min_{key}_m"], s[f"min_{key}_bound_m"]
        if not with_stations and key == "obstacle_distance":
            assert m is None and bound is None  # no pairs: no distance
            continue
        # the exact minimum over the exactly evaluated commands ...
        assert m == pytest.approx(ends[:, c].min(), rel=1e-5)
        # ... and a lower bound on every judged command: the true minimum lies between
        assert bound <= minima[:, c].min() * (1 + 1e-5) <= m * (1 + 2e-5)
    worst = stream.commands[5 * int(np.argmin(ends[:, 0]))][0]
    assert s["min_table_pair"] == exact.judge(worst).table_pair


def test_a_cycle_that_leaves_joints_out_is_still_evaluated_once(
        arm: RobotModel, bus: can.BusABC) -> None:
    stream = _Stream(arm, bus, (True,))
    mon = stream.monitors[0]
    q = np.array(BASES["clear"])
    stream.cycle(q, range(5), 0.02)
    for _ in range(20):
        q = q + np.array([0.003, -0.003, 0.003, 0.0, 0.0])
        stream.cycle(q, (0, 1, 2), 0.02)  # joints 4 and 5 hold
    # the start broadcast ends the cycle: the next command is evaluated exactly
    assert mon.commands_judged == 1 + 60 and mon.exact_evaluations == 1 + 19
    assert mon.unsafe_commands == 0


def test_a_reversing_joint_keeps_its_largest_excursion(arm: RobotModel, exact: Judge,
                                                       bus: can.BusABC) -> None:
    stream = _Stream(arm, bus, (True, False))
    fast = stream.monitors[0]
    q = np.array(BASES["station A"])  # 0.4 mm from the station
    stream.cycle(q, range(5), 0.02)
    for k in range(40):
        # the wrist joints reverse every cycle while joints 1-3 creep
        wiggle = 0.004 * (-1) ** k
        q = q + np.array([-0.0005, 0.0003, -0.0003, wiggle, -wiggle])
        stream.cycle(q, (4, 3, 0, 1, 2), 0.02)
    for c, prev, _, _, (by_fast, by_slow) in stream.commands:
        if _closest(exact, c) <= -EPS:
            assert by_fast and by_slow
        if not by_fast:
            assert _not_touching(exact, c)
            if prev is not None:
                for s in (0.25, 0.5, 0.75):
                    assert _not_touching(exact, prev + s * (c - prev))
    # the reversals did not stop the bound from certifying (the envelope keeps the largest
    # excursion per joint instead of needing a monotone path from the anchor)
    assert fast.certified_by_bound > 100
    assert fast.exact_evaluations + fast.certified_by_bound == fast.commands_judged


def test_the_bus_time_source(arm: RobotModel) -> None:
    """Frames that carry simulated time (from 0 s) are judged on the simulated clock."""
    clock = _Clock()
    channel = "fast-path-clock"
    with can.Bus(interface="virtual", channel=channel, preserve_timestamps=True) as tx, \
            can.Bus(interface="virtual", channel=channel) as rx:
        mon = BusMonitor(rx, arm, joint_ids=IDS, table_height=0.0, halt_on_violation=False,
                         velocity_horizon=0.05, clock=clock)
        q = np.array(BASES["clear"])
        clock.t = 1.0
        for j, v in zip(IDS, q, strict=True):
            tx.send(_frame(p.encode_move_step(j, float(v), 0.02, extended=True), clock.t))
        ack = bytes((0x0B, 0x11)) + struct.pack("<fBB", q[1], 0x10, 0)
        tx.send(_frame(p.encode_move_vel(2, 0.4, extended=True), clock.t))  # pitches down
        tx.send(_frame((p.ID_ACK + 2, ack), clock.t))
        assert mon.poll() == 7
        assert mon.decoder.command_time[1] == 1.0  # the frame's simulated timestamp
        assert mon.unsafe_commands == 0
        # the host falls silent: poll() watches on the simulated clock, not time.time()
        while mon.unsafe_commands == 0 and clock.t < 20.0:
            clock.t += 0.02
            mon.poll()
        assert 1.0 < clock.t < 20.0
        v = mon.violations[0]
        assert v.time == pytest.approx(clock.t)
        expected = q.copy()
        expected[1] += 0.4 * (clock.t - 1.0 + 0.05)
        np.testing.assert_allclose(v.configuration, expected, atol=1e-6)
        # a frame whose timestamp is far from the clock (an epoch stamp) takes the clock's
        tx.send(_frame(p.encode_move_step(1, 0.0, 0.02, extended=True), 1.8e9))
        mon.poll()
        assert mon.decoder.command_time[0] == clock.t


def _stream_of(base: str, steps: list[list[float]]) -> list[np.ndarray]:
    q = np.array(BASES[base])
    out = [q]
    for s in steps:
        q = q + np.array(s)
        out.append(q)
    return out


@settings(max_examples=40)
@given(base=st.sampled_from(sorted(BASES)),
       steps=st.lists(st.lists(st.one_of(st.floats(-0.01, 0.01), st.floats(-0.6, 0.6)),
                               min_size=5, max_size=5), min_size=1, max_size=12))
def test_culled_exact_evaluations_equal_every_pair(arm: RobotModel, exact: Judge, base: str,
                                                   steps: list[list[float]]) -> None:
    culled = Judge(arm, table_height=0.0, obstacles=STATIONS)
    for q in _stream_of(base, steps):
        a, b = culled.judge(q), exact.judge(q)
        da = (a.table_clearance, a.obstacle_distance, a.self_distance)
        db = (b.table_clearance, b.obstacle_distance, b.self_distance)
        # the same minima up to coal's accuracy (its warm start: 2e-6 m), so the same pair
        # or one as close; in contact the same sign (coal's depth is EPA's estimate)
        for x, y in zip(da, db, strict=True):
            if y > 0.0:
                assert abs(x - y) <= 4e-6 or x == y == math.inf
            else:
                assert x <= 0.0
        if min(abs(v) for v in db) > EPS:
            assert a.safe == b.safe
    assert culled.scene.pairs_evaluated <= exact.scene.pairs_evaluated


@settings(max_examples=40)
@given(u=st.lists(st.floats(-1.0, 1.0), min_size=5, max_size=5),
       dq=st.lists(st.floats(-0.3, 0.3), min_size=5, max_size=5),
       s=st.lists(st.floats(0.0, 1.0), min_size=5, max_size=5))
def test_pair_rates_bound_every_pair_over_the_box(arm: RobotModel, u: list[float],
                                                  dq: list[float], s: list[float]) -> None:
    scene = CollisionScene(arm, 0.0, STATIONS, cull=False)
    q = np.array(u) * 1.9
    step = np.array(dq)
    inside = q + np.array(s) * step  # a configuration of the box between q and q + step
    change = scene.rates @ np.abs(step)
    for cat in scene.categories:
        at = slice(cat.start, cat.start + len(cat.names))
        d0 = scene.all_distances(cat, q)
        for other in (q + step, inside):
            d1 = scene.all_distances(cat, other)
            # separations (coal's penetration depths are EPA's estimates), up to coal's
            # accuracy: 2e-6 m above the converged value
            apart = (d0 > 0) & (d1 > 0)
            assert np.all(np.abs(d1 - d0)[apart] <= change[at][apart] + 4e-6), cat.names


def test_fast_path_off_is_the_exact_monitor(arm: RobotModel, bus: can.BusABC) -> None:
    stream = _Stream(arm, bus, (False,))
    mon = stream.monitors[0]
    q = np.array(BASES["clear"])
    for k in range(5):
        stream.cycle(q + 0.002 * k, range(5), 0.02)
    assert mon.exact_evaluations == mon.commands_judged == 21
    s = mon.summary()
    for key in ("table_clearance", "obstacle_distance", "self_distance"):
        assert s[f"min_{key}_bound_m"] == s[f"min_{key}_m"]
    assert math.isfinite(s["min_obstacle_distance_m"])
