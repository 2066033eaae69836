"""Bus monitor cost per control cycle and throughput against a saturated 1 Mbit/s bus.

Measures (1) decoding alone (frames/s, the decoder on pre-built frames of one control cycle
without judging), (2) one exact judgement (coal through Pinocchio: table, two obstacle
boxes, the non-neighbour pairs; limits and velocity): on random configurations (every pair
evaluated: the previous configuration is far) and along the session path below (only the
pairs the reach bound cannot rule out go to coal), and the motion bound between consecutive
commands, (3) the async cycle mix, the traffic of the driver without SYNC_MOTION (the
default: each of the 5 step frames completes a command, then 5 ACKs and the start broadcast
``0F``) along a session path that comes within 0.4 mm of a station box, 3 mm of the table
and 7.6 mm of the other station: per cycle the monitor's cost (``handle()``: decode +
judge, frames carrying simulated time, the monitor on that clock) with the fast path on and
off, exact evaluations per cycle, cycles/s and configurations judged/s against what a
saturated bus can carry; then the same through ``poll()`` on a python-can virtual bus
(receive included), and DLC-6 step frames back to back without ACKs (adversarial async),
(4) ``poll()`` on the sync cycle mix.
The bus side uses the worst-case frame lengths of ``hardware/powercube/budget.py``.
Run: ``python -m bench monitor``.
"""

from __future__ import annotations

import logging
import time
from collections.abc import Callable

import can
import numpy as np

from bench.reference import ratio, reference_us
from hardware.powercube import budget
from hardware.powercube import protocol as p
from modelctl.model import RobotModel
from modelctl.monitor import BusMonitor, CommandDecoder, Judge
from modelctl.monitor.sweep import MotionBound
from modelctl.resources import ARM_URDF, shipped_urdf
from modelctl.scene.obstacle import Box

BITRATE = 1_000_000
IDS = (1, 2, 3, 4, 5)
N_DECODE_CYCLES = 4000
N_JUDGE = 3000
N_POLL_CYCLES = 1500  # sync cycle mix
ROUNDS = 3
Q0 = np.array([0.0, -0.5, 0.5, 0.5, 0.0])
#: the session path: from Q0 to within 0.4 mm of station A, 3.0 mm of the table, 7.6 mm of
#: station B and back each time, at most 4 mrad per joint per 10 ms cycle, a 30-cycle dwell
#: at each (cutting)
WAYPOINTS = (np.array([0.26, -0.65, 0.69, 0.75, -0.28]),
             np.array([0.15, -0.35, 0.46, 0.63, 0.17]),
             np.array([-0.39, -0.68, 0.72, 0.35, 0.35]))


def _stations() -> list[Box]:
    out = []
    for name, xyz in (("station A", (0.45, 0.25, 0.10)), ("station B", (0.45, -0.25, 0.10))):
        pose = np.eye(4)
        pose[:3, 3] = xyz
        out.append(Box(name, pose, np.array([0.12, 0.12, 0.20])))
    return out


def session_path() -> np.ndarray:
    """Configurations of the session path, one per 10 ms cycle (cosine speed profile)."""
    out = []
    for w in WAYPOINTS:
        for a, b in ((Q0, w), (w, Q0)):
            n = int(np.ceil(np.abs(b - a).max() / 0.004 * np.pi / 2))
            s = 0.5 - 0.5 * np.cos(np.pi * np.arange(n) / n)
            out.extend(a + si * (b - a) for si in s)
            if b is w:
                out.extend([w] * 30)
    return np.array(out)


def _cycle_frames(q: np.ndarray) -> list[tuple[int, bytes]]:
    """One driver cycle: 5 extended steps, 5 extended ACKs, the start broadcast."""
    frames = [p.encode_move_step(j, float(v), 0.02, extended=True) for j, v in zip(IDS, q,
                                                                                  strict=True)]
    frames += [(p.ID_ACK + j, bytes((0x0B, 0x10)) + np.float32(v).tobytes() + b"\x20\x00")
               for j, v in zip(IDS, q, strict=True)]
    frames.append(p.encode_start_motion_all())
    return frames


def _async_frames(path: np.ndarray, acks: bool = True) -> list[list[tuple[int, bytes]]]:
    """Per cycle the frames of the driver without SYNC_MOTION: steps to the new targets,
    ACKs with the previous ones (where each module was), the start broadcast."""
    out = []
    prev = path[0]
    for q in path:
        frames = [p.encode_move_step(j, float(v), 0.02, extended=True)
                  for j, v in zip(IDS, q, strict=True)]
        if acks:
            frames += [(p.ID_ACK + j, bytes((0x0B, 0x10)) + np.float32(v).tobytes()
                        + b"\x20\x00") for j, v in zip(IDS, prev, strict=True)]
            frames.append(p.encode_start_motion_all())
        out.append(frames)
        prev = q
    return out


class _SimClock:
    def __init__(self) -> None:
        self.t = 0.0

    def __call__(self) -> float:
        return self.t


def _monitor(bus: can.BusABC, model: RobotModel, stations: list[Box], *, fast: bool,
             clock: Callable[[], float] = time.time) -> BusMonitor:
    mon = BusMonitor(bus, model, joint_ids=IDS, table_height=0.0, obstacles=stations,
                     halt_on_violation=False, fast_path=fast, clock=clock)
    for j in IDS:  # SYNC_MOTION cleared, as the driver writes it at start
        arb, data = p.encode_set_param(j, p.Param.ACT_CONFIG, 0)
        mon.handle(can.Message(arbitration_id=arb, data=data, is_extended_id=False,
                               timestamp=clock()))
    return mon


def _handle_run(model: RobotModel, stations: list[Box], cycles: list[list[can.Message]],
                fast: bool) -> tuple[float, BusMonitor]:
    """Seconds (CPU time of this process) to hand every frame to ``handle()`` (the
    monitor's bus is never read: the frames come straight in)."""
    clock = _SimClock()
    with can.Bus(interface="virtual", channel=f"bench-monitor-{time.monotonic_ns()}") as bus:
        mon = _monitor(bus, model, stations, fast=fast, clock=clock)
        handle = mon.handle
        t0 = time.process_time()
        for k, frames in enumerate(cycles):
            clock.t = 0.01 * k
            for m in frames:
                handle(m)
        return time.process_time() - t0, mon


def main() -> None:
    logging.getLogger("modelctl.monitor").setLevel(logging.ERROR)
    ref = reference_us()
    print(f"reference (Pinocchio FK + frame Jacobian): {ref:.2f} µs")
    model = RobotModel.from_urdf(shipped_urdf(ARM_URDF))
    stations = _stations()

    # -- the bus --------------------------------------------------------------------------
    w = budget.frame_bits_worst
    cycle_bits = 5 * w(8) + 5 * w(8) + w(2)
    cycles_per_s = BITRATE / cycle_bits
    cycle_frames_per_s = 11 * cycles_per_s
    start_frames_per_s = BITRATE / w(1)
    async_judgements_per_s = BITRATE / w(6)  # a ramp/velocity frame each, no ACKs
    step_judgements_per_s = BITRATE / w(8)  # extended step frames back to back
    sync_judgements_per_s = BITRATE / (w(6) + w(1))  # one motion frame + one 0F each
    print(f"saturated 1 Mbit/s bus, worst-case stuffing: cycle mix (5 steps + 5 ACKs + 0F) "
          f"{cycle_bits} bits = {cycles_per_s:.0f} cycles/s = {cycle_frames_per_s:.0f} frames/s;"
          f" back-to-back 0F (DLC 1, {w(1)} bits) {start_frames_per_s:.0f} frames/s")
    print(f"  judgement demand: sync cycle mix {cycles_per_s:.0f}/s; async cycle mix (a "
          f"judgement per step frame) {5 * cycles_per_s:.0f}/s; adversarial async (DLC-6 "
          f"motion frames back to back) {async_judgements_per_s:.0f}/s, extended steps (DLC "
          f"8) back to back {step_judgements_per_s:.0f}/s; adversarial sync (one motion frame "
          f"+ 0F) {sync_judgements_per_s:.0f}/s")

    # -- decoding alone -------------------------------------------------------------------
    rng = np.random.default_rng(0)
    frames = [f for k in range(N_DECODE_CYCLES)
              for f in _cycle_frames(Q0 + 0.001 * np.sin(0.01 * k))]
    dec = CommandDecoder(IDS)
    for j in IDS:
        dec.decode(*p.encode_set_param(j, p.Param.ACT_CONFIG, int(p.Config.SYNC_MOTION)))
    decode = dec.decode
    times = []
    for _ in range(5):
        t0 = time.perf_counter()
        for arb, data in frames:
            if decode(arb, data):
                dec.mark_judged()
        times.append((time.perf_counter() - t0) / len(frames))
    per_frame = float(np.median(times)) * 1e6
    decode_rate = 1e6 / per_frame
    print(f"decode: {per_frame:.2f} µs/frame ({ratio(per_frame, ref)}) = {decode_rate:,.0f} "
          f"frames/s; x{decode_rate / start_frames_per_s:.1f} the back-to-back 0F rate, "
          f"x{decode_rate / cycle_frames_per_s:.1f} the cycle-mix frame rate")

    # -- one judgement --------------------------------------------------------------------
    judge = Judge(model, table_height=0.0, obstacles=stations, cull=False)
    Q = model.sample(rng, N_JUDGE)
    speed = np.full(model.nv, 0.1)
    # per configuration the fastest of 3 calls: the cost of that configuration without the
    # shared machine's scheduler stalls (the single-call p99 is printed too)
    samples = np.empty((N_JUDGE, 3))
    for n, q in enumerate(Q):
        for k in range(3):
            t0 = time.perf_counter()
            judge.judge(q, speed)
            samples[n, k] = time.perf_counter() - t0
    raw99 = np.percentile(samples[:, 0], 99) * 1e6
    samples = samples.min(axis=1)
    med, p99 = np.median(samples) * 1e6, np.percentile(samples, 99) * 1e6
    print(f"judge, every pair ({judge.scene.pair_count} exact pairs: "
          f"{len(judge.scene.table.names)} table, {len(judge.scene.obstacles.names)} obstacle, "
          f"{len(judge.scene.self.names)} self), random configurations: median {med:.1f} µs "
          f"({ratio(med, ref)}), p99 {p99:.1f} µs ({ratio(p99, ref)}) (single calls, with the "
          f"machine's stalls: p99 {raw99:.1f} µs)")
    path = session_path()
    culled = Judge(model, table_height=0.0, obstacles=stations)
    best = np.inf
    for _ in range(ROUNDS):
        t0 = time.perf_counter()
        for q in path:
            culled.judge(q, speed)
        best = min(best, (time.perf_counter() - t0) / len(path))
    pairs = culled.scene.pairs_evaluated / (ROUNDS * len(path))
    print(f"judge along the session path ({len(path)} cycles), only the pairs the reach "
          f"bound leaves to coal ({pairs:.1f} of {culled.scene.pair_count} per judgement): "
          f"{best * 1e6:.1f} µs ({ratio(best * 1e6, ref)}) per judgement")
    # the motion bound between consecutive commands (closed form: no exact check)
    sweep = MotionBound(judge.scene)
    qa = Q0
    ra = judge.judge(qa)
    da = np.array([ra.table_clearance, ra.obstacle_distance, ra.self_distance])
    steps = qa + rng.uniform(-0.004, 0.004, size=(N_JUDGE, model.nv))
    dbs = []
    for qb in steps:
        rb = judge.judge(qb)
        dbs.append(np.array([rb.table_clearance, rb.obstacle_distance, rb.self_distance]))
    ssamples = np.empty((N_JUDGE, 3))
    evaluations = 0
    for n, (qb, db) in enumerate(zip(steps, dbs, strict=True)):
        for k in range(3):
            t0 = time.perf_counter()
            evaluations += sweep.check(qa, da, qb, db).evaluations
            ssamples[n, k] = time.perf_counter() - t0
    ssamples = ssamples.min(axis=1)
    smed, sp99 = np.median(ssamples) * 1e6, np.percentile(ssamples, 99) * 1e6
    print(f"motion bound, steps of up to 4 mrad per joint (teleoperation at 100 Hz): median "
          f"{smed:.1f} µs ({ratio(smed, ref)}), p99 {sp99:.1f} µs; {evaluations} exact checks "
          f"in {3 * N_JUDGE} checks")

    # -- the async cycle mix along the session path ----------------------------------------
    msgs = [[can.Message(arbitration_id=a, data=d, is_extended_id=False, timestamp=0.01 * k)
             for a, d in frames] for k, frames in enumerate(_async_frames(path))]
    n_cycles = len(msgs)
    demand = 5 * cycles_per_s
    # the machine's speed drifts within a run: this section's ratios take a reference timed
    # right before it
    ref = reference_us()
    results = {}
    for fast in (True, False):
        runs = [_handle_run(model, stations, msgs, fast) for _ in range(ROUNDS)]
        elapsed, mon = min(runs, key=lambda r: r[0])
        results[fast] = elapsed, mon
    print(f"async cycle mix along the session path: {n_cycles} cycles = "
          f"{n_cycles * 11} frames, {results[True][1].commands_judged} commands; handle() "
          f"(decode + judge), CPU time, best of {ROUNDS} (reference before it: {ref:.2f} µs):")
    for fast in (True, False):
        elapsed, mon = results[fast]
        per = elapsed / n_cycles * 1e6
        cyc = n_cycles / elapsed
        judged = mon.commands_judged / elapsed
        pairs = mon.judge.scene.pairs_evaluated / max(1, mon.exact_evaluations)
        print(f"  fast path {'on ' if fast else 'off'}: {per:.1f} µs/cycle ({ratio(per, ref)}), "
              f"{mon.exact_evaluations / n_cycles:.2f} exact evaluations/cycle "
              f"({mon.certified_by_bound} commands certified by the bound, "
              f"{mon.sweep_evaluations} sweep checks, {pairs:.1f} pairs per exact "
              f"evaluation); "
              f"{cyc:,.0f} cycles/s = x{cyc / cycles_per_s:.1f} a saturated bus "
              f"({cycles_per_s:.0f} cycles/s), {judged:,.0f} configurations judged/s = "
              f"x{judged / demand:.1f} its {demand:.0f}/s; unsafe {mon.unsafe_commands}")
    fast_mon, slow_mon = results[True][1], results[False][1]
    for key in ("table_clearance", "obstacle_distance", "self_distance"):
        a, b = fast_mon.summary(), slow_mon.summary()
        print(f"  min {key}: fast path {a[f'min_{key}_m'] * 1000:.3f} mm exact over the exact "
              f"evaluations, >= {a[f'min_{key}_bound_m'] * 1000:.3f} mm over every command; "
              f"every command exact {b[f'min_{key}_m'] * 1000:.3f} mm")

    # back to back: extended steps without ACKs or 0F, one command each
    steps_only = [[can.Message(arbitration_id=a, data=d, is_extended_id=False,
                               timestamp=0.01 * k) for a, d in frames]
                  for k, frames in enumerate(_async_frames(path, acks=False))]
    elapsed, mon = min((_handle_run(model, stations, steps_only, True) for _ in range(ROUNDS)),
                       key=lambda r: r[0])
    per = elapsed / mon.commands_judged * 1e6
    rate = mon.commands_judged / elapsed
    print(f"  extended steps back to back (no ACKs, no 0F), fast path on: {per:.1f} µs per "
          f"command ({ratio(per, ref)}) = {rate:,.0f} judged/s = "
          f"x{rate / step_judgements_per_s:.1f} the {step_judgements_per_s:.0f}/s such a bus "
          f"carries; "
          f"{mon.exact_evaluations / mon.commands_judged:.2f} exact evaluations per command")

    # the same async mix through poll() on a python-can virtual bus (receive included)
    for fast in (True, False):
        channel = f"bench-monitor-{time.monotonic_ns()}"
        with can.Bus(interface="virtual", channel=channel) as tx, \
                can.Bus(interface="virtual", channel=channel) as rx:
            mon = _monitor(rx, model, stations, fast=fast)
            t_poll = 0.0
            for frames in msgs:
                for m in frames:
                    tx.send(m)
                t0 = time.process_time()
                mon.poll()
                t_poll += time.process_time() - t0
        n = n_cycles
        per = t_poll / n * 1e6
        print(f"  poll() once per cycle on a virtual bus, fast path {'on ' if fast else 'off'}: "
              f"{per:.1f} µs/cycle ({ratio(per, ref)}) = {n / t_poll:,.0f} cycles/s, "
              f"x{n / t_poll / cycles_per_s:.1f} a saturated bus")

    # per scenario: judgements/s the bus can demand, the time each may take after decoding
    jm = (results[True][0] / fast_mon.commands_judged * 1e6) - 11 / 5 * per_frame
    print(f"per judgement in the async mix with the fast path (cycle cost / 5, decoding "
          f"taken out): {jm:.1f} µs; exact judgement + motion bound: median {med + smed:.1f} µs"
          f", p99 {p99 + sp99:.1f} µs")
    for name, demand_s, frames_each, cost in (
            ("sync cycle mix", cycles_per_s, 11.0, med + smed),
            ("async cycle mix", 5 * cycles_per_s, 11.0 / 5, jm),
            ("adversarial sync", sync_judgements_per_s, 2.0, med + smed),
            ("adversarial async", async_judgements_per_s, 1.0, jm)):
        budget_us = 1e6 / demand_s
        left = budget_us - frames_each * per_frame
        print(f"  {name}: {demand_s:,.0f} judgements/s = {budget_us:.0f} µs each, {left:.0f} µs "
              f"left after decoding; a judgement uses {cost / left:.0%} of it")

    # -- the sync cycle mix: virtual bus + poll() -----------------------------------------
    channel = f"bench-monitor-{time.monotonic_ns()}"
    with can.Bus(interface="virtual", channel=channel) as tx, \
            can.Bus(interface="virtual", channel=channel) as rx:
        mon = BusMonitor(rx, model, joint_ids=IDS, table_height=0.0, obstacles=stations,
                         halt_on_violation=False)
        for j in IDS:
            arb, data = p.encode_set_param(j, p.Param.ACT_CONFIG, int(p.Config.SYNC_MOTION))
            tx.send(can.Message(arbitration_id=arb, data=data, is_extended_id=False))
        mon.poll()
        sync_msgs = [can.Message(arbitration_id=a, data=d, is_extended_id=False)
                     for k in range(N_POLL_CYCLES)
                     for a, d in _cycle_frames(Q0 + 0.002 * np.sin(0.05 * k))]
        for m in sync_msgs:
            tx.send(m)
        t0 = time.perf_counter()
        handled = mon.poll()
        elapsed = time.perf_counter() - t0
    rate = handled / elapsed
    cyc = mon.commands_judged / elapsed
    per = elapsed / handled * 1e6
    print(f"poll() on a virtual bus, sync cycle mix: {handled} frames, {mon.commands_judged} "
          f"judgements in {elapsed * 1e3:.0f} ms: {per:.1f} µs/frame ({ratio(per, ref)}) = "
          f"{rate:,.0f} frames/s, {cyc:,.0f} cycles/s; x{cyc / cycles_per_s:.1f} a saturated "
          f"1 Mbit/s bus ({cycles_per_s:.0f} cycles/s); unsafe {mon.unsafe_commands}")
    print(f"reference at the end: {reference_us():.2f} µs")
