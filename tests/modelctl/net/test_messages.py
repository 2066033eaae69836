"""The messages and the clock exchange, checked by independent arithmetic."""

from __future__ import annotations

import math

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from modelctl.net.clock_sync import ClockSync, DelayStats
from modelctl.net.faults import FaultPlan, FaultShim
from modelctl.net.messages import (
    READING_SIZE,
    RED_CUT,
    VERSION,
    ArmState,
    MessageError,
    StateEncoder,
    decode_json,
    decode_reading,
    decode_state,
    encode_json,
    encode_reading,
)
from modelctl.net.publisher import mirror_progress

finite = st.floats(-1e6, 1e6, allow_nan=False)


@given(seq=st.integers(0, 2 ** 63), t=finite, j=st.lists(finite, min_size=6, max_size=6),
       b=st.integers(0, 15), es=st.integers(-1, 2 ** 62), et=finite)
def test_reading_round_trip(seq: int, t: float, j: list[float], b: int, es: int,
                            et: float) -> None:
    data = encode_reading(seq, t, np.array(j), b, es, et)
    assert len(data) == READING_SIZE
    r = decode_reading(data)
    assert (r.seq, r.t_send, r.buttons, r.echo_seq, r.echo_t_recv) == (seq, t, b, es, et)
    assert r.joints.tolist() == j
    assert decode_reading(encode_reading(seq, t, np.array(j), b, flags=1)).flags == 1


def test_bad_readings_are_refused() -> None:
    good = encode_reading(1, 0.5, np.zeros(6), 2)
    other_version = good[:2] + bytes([VERSION + 1]) + good[3:]
    for bad in (good[:-1], good + b"\0", b"XX" + good[2:], other_version,
                encode_reading(1, math.nan, np.zeros(6), 2),
                encode_reading(1, 0.5, np.array([0, 0, math.inf, 0, 0, 0.0]), 2),
                encode_reading(1, 0.5, np.zeros(6), 16),
                encode_reading(1, 0.5, np.zeros(6), 2, flags=0x80)):
        with pytest.raises(MessageError):
            decode_reading(bad)


def test_state_round_trip_and_the_task_mirror() -> None:
    from modelctl.scene.scene import Scene
    from modelctl.scene.task import TaskState

    enc = StateEncoder(5, 4, 3)
    s = ArmState(7, 1.25, 3.5, 350, 2, 0b101, 1, 9, 1.0, 1.1, 0.002, 0.0005, -0.3, 0, 2, 5, 1,
                 q_meas=np.arange(5.0), q_sent=np.arange(5.0) + 1, tip=np.array([.1, .2, .3]),
                 force=np.array([0.5, -1.25, 0.0]),
                 margins=np.array([.01, .02, math.nan, .04]),
                 progress=bytes([RED_CUT, 0, 2 | 8]), black_cut=bytes([0, 0b10, 0]))
    d = decode_state(enc.encode(s))
    assert (d.seq, d.t_send, d.loop_t, d.cycles, d.status, d.flags, d.link) == \
        (7, 1.25, 3.5, 350, 2, 0b101, 1)
    assert d.engaged and not d.holding and d.link_state == "fresh"
    assert d.q_sent.tolist() == [1, 2, 3, 4, 5] and d.tip.tolist() == [.1, .2, .3]
    assert np.isnan(d.margins[2]) and d.margins[3] == .04
    assert d.force.tolist() == [0.5, -1.25, 0.0]
    with pytest.raises(MessageError):
        decode_state(enc.encode(s)[:-1])
    s.force = np.array([math.nan, 0.0, 0.0])          # a force that is not a number
    with pytest.raises(MessageError, match="force"):
        decode_state(enc.encode(s))
    scene = Scene.load(__import__("modelctl.resources", fromlist=["x"]).shipped_urdf(
        "schunk_5dof.urdf").with_suffix(".scene.toml"), 0.0)
    task = TaskState(scene)
    mirror_progress(task, d.progress, d.black_cut)
    assert task.progress[0].red_cut and task.progress[1].black_cut == [1]
    assert task.progress[2].lost == "knocked" and not task.standing[2]
    assert task.current == 1


def test_json_messages() -> None:
    assert decode_json(encode_json({"end": "duration"}), "x")["end"] == "duration"
    for bad in (b"{", b"[]", b'{"version": 99}'):
        with pytest.raises(MessageError):
            decode_json(bad, "x")


@settings(max_examples=200)
@given(theta=st.floats(-100, 100), d_out=st.floats(0, 0.5), d_back=st.floats(0, 0.5),
       hold=st.floats(0, 0.05), t1=st.floats(0, 1e4))
def test_offset_within_half_the_round_trip(theta: float, d_out: float, d_back: float,
                                           hold: float, t1: float) -> None:
    # the true clocks: arm = operator + theta; one exchange with the given one-way delays
    t2 = t1 + d_out + theta
    t3 = t2 + hold
    t4 = t3 - theta + d_back
    c = ClockSync()
    assert c.add(t1, t2, t3, t4)
    assert c.round_trip == pytest.approx(d_out + d_back, abs=1e-6)
    assert abs(c.offset - theta) <= (d_out + d_back) / 2 + 1e-6
    assert c.offset == pytest.approx(theta + (d_out - d_back) / 2, abs=1e-6)


def test_offset_keeps_the_least_delayed_exchange() -> None:
    rng = np.random.default_rng(1)
    c, theta = ClockSync(), 12.5
    for k in range(64):
        t1 = float(k)
        d_out, d_back = 0.001 + rng.exponential(0.05), 0.001 + rng.exponential(0.05)
        if k == 30:
            d_out = d_back = 0.001                      # one clean exchange
        c.add(t1, t1 + d_out + theta, t1 + d_out + theta, t1 + d_out + d_back)
    assert c.offset == pytest.approx(theta, abs=1e-9)
    assert not c.add(5.0, 4.0, 3.0, 2.0)                 # impossible order: ignored


def test_jitter_of_a_constant_delay_is_zero_and_of_alternating_is_positive() -> None:
    a, b = DelayStats(), DelayStats()
    for k in range(200):
        a.arrival(k * 0.001, k * 0.001 + 0.05)
        b.arrival(k * 0.001, k * 0.001 + (0.05 if k % 2 else 0.06))
    assert a.jitter < 1e-12                             # rounding only
    assert b.jitter == pytest.approx(0.01, rel=0.05)    # J → mean |D| = 10 ms


def test_fault_shim_is_seeded_and_does_what_it_says() -> None:
    out: list[int] = []
    shim = FaultShim(FaultPlan(delay=0.01, loss=0.1, duplicate=0.1, seed=2), out.append)
    for k in range(1000):
        shim.push(k * 0.001, k)
        shim.pump(k * 0.001)
    shim.pump(10.0)
    f = shim.counts()
    assert 50 < f["lost"] < 150 and 50 < f["duplicated"] < 150
    assert len(out) == 1000 - f["lost"] + f["duplicated"]
    cut: list[int] = []
    c = FaultShim(FaultPlan(cut_at=0.1, cut_for=0.2), cut.append)
    for k in range(500):
        c.push(k * 0.001, k)
    c.pump(10.0)
    assert cut == [k for k in range(500) if not 0.1 <= k * 0.001 < 0.1 + 0.2]
    assert 190 <= 500 - len(cut) <= 210
