"""Bus monitor throughput against a saturated 1 Mbit/s bus.

Measures (1) decoding alone (frames/s, the decoder on pre-built frames of one control cycle
without judging), (2) one exact judgement (coal through Pinocchio: table, two obstacle
boxes, the non-neighbour pairs; limits and velocity), median and p99 over random
configurations, and the motion bound between consecutive commands, (3) the whole path as
the simulated loop runs it: frames queued on a python-can virtual bus and drained by
``BusMonitor.poll()`` (receive + decode + judge + motion bound).
The bus side uses the worst-case frame lengths of ``hardware/powercube/budget.py``.
Run: ``python -m bench monitor``.
"""

from __future__ import annotations

import time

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
N_POLL_CYCLES = 1500


def _stations() -> list[Box]:
    out = []
    for name, xyz in (("station A", (0.45, 0.25, 0.10)), ("station B", (0.45, -0.25, 0.10))):
        pose = np.eye(4)
        pose[:3, 3] = xyz
        out.append(Box(name, pose, np.array([0.12, 0.12, 0.20])))
    return out


def _cycle_frames(q: np.ndarray) -> list[tuple[int, bytes]]:
    """One driver cycle: 5 extended steps, 5 extended ACKs, the start broadcast."""
    frames = [p.encode_move_step(j, float(v), 0.02, extended=True) for j, v in zip(IDS, q,
                                                                                  strict=True)]
    frames += [(p.ID_ACK + j, bytes((0x0B, 0x10)) + np.float32(v).tobytes() + b"\x20\x00")
               for j, v in zip(IDS, q, strict=True)]
    frames.append(p.encode_start_motion_all())
    return frames


def main() -> None:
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
    sync_judgements_per_s = BITRATE / (w(6) + w(1))  # one motion frame + one 0F each
    print(f"saturated 1 Mbit/s bus, worst-case stuffing: cycle mix (5 steps + 5 ACKs + 0F) "
          f"{cycle_bits} bits = {cycles_per_s:.0f} cycles/s = {cycle_frames_per_s:.0f} frames/s;"
          f" back-to-back 0F (DLC 1, {w(1)} bits) {start_frames_per_s:.0f} frames/s")
    print(f"  judgement demand: sync cycle mix {cycles_per_s:.0f}/s; async cycle mix (a "
          f"judgement per step frame) {5 * cycles_per_s:.0f}/s; adversarial async (DLC-6 "
          f"motion frames back to back) {async_judgements_per_s:.0f}/s; adversarial sync "
          f"(one motion frame + 0F) {sync_judgements_per_s:.0f}/s")

    # -- decoding alone -------------------------------------------------------------------
    rng = np.random.default_rng(0)
    q0 = np.array([0.0, -0.5, 0.5, 0.5, 0.0])
    frames = [f for k in range(N_DECODE_CYCLES)
              for f in _cycle_frames(q0 + 0.001 * np.sin(0.01 * k))]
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
    judge = Judge(model, table_height=0.0, obstacles=stations)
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
    print(f"judge ({judge.scene.pair_count} exact pairs: {len(judge.scene.table.names)} table, "
          f"{len(judge.scene.obstacles.names)} obstacle, {len(judge.scene.self.names)} self): "
          f"median {med:.1f} µs ({ratio(med, ref)}), p99 {p99:.1f} µs ({ratio(p99, ref)}) -> "
          f"{1e6 / med:,.0f} judgements/s at the median, {1e6 / p99:,.0f}/s at p99 (single calls, "
          f"with the machine's stalls: p99 {raw99:.1f} µs)")
    # the motion bound between consecutive commands (closed form: no exact check)
    sweep = MotionBound(judge.scene)
    qa = q0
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
    med, p99 = med + smed, p99 + sp99
    print(f"judge + motion bound: median {med:.1f} µs, p99 {p99:.1f} µs (used below)")

    # per scenario: judgements/s the bus can demand and frames decoded per judgement
    for name, demand, frames_each in (("sync cycle mix", cycles_per_s, 11.0),
                                      ("async cycle mix", 5 * cycles_per_s, 11.0 / 5),
                                      ("adversarial sync", sync_judgements_per_s, 2.0),
                                      ("adversarial async", async_judgements_per_s, 1.0)):
        budget_us = 1e6 / demand
        left = budget_us - frames_each * per_frame
        print(f"  {name}: {demand:,.0f} judgements/s = {budget_us:.0f} µs each, {left:.0f} µs "
              f"left after decoding; the p99 judgement uses {p99 / left:.0%} of it "
              f"(median {med / left:.0%})")

    # -- the whole path: virtual bus + poll() ---------------------------------------------
    channel = f"bench-monitor-{time.monotonic_ns()}"
    with can.Bus(interface="virtual", channel=channel) as tx, \
            can.Bus(interface="virtual", channel=channel) as rx:
        mon = BusMonitor(rx, model, joint_ids=IDS, table_height=0.0, obstacles=stations,
                         halt_on_violation=False)
        for j in IDS:
            arb, data = p.encode_set_param(j, p.Param.ACT_CONFIG, int(p.Config.SYNC_MOTION))
            tx.send(can.Message(arbitration_id=arb, data=data, is_extended_id=False))
        mon.poll()
        msgs = [can.Message(arbitration_id=a, data=d, is_extended_id=False)
                for k in range(N_POLL_CYCLES)
                for a, d in _cycle_frames(q0 + 0.002 * np.sin(0.05 * k))]
        for m in msgs:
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
