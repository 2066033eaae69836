"""Replay of a recorded master trajectory: timing, interpolation, the end, bad files."""

from __future__ import annotations

import numpy as np
import pytest
from hypothesis import given
from hypothesis import strategies as st

from hardware.masters import MasterInputError, ReplayMaster, read_replay_csv, write_replay_csv
from modelctl.clock import SimClock
from modelctl.seams import CUT, DEADMAN, DeviceError, Master, MasterState

HEADER = "time,j1,j2,j3,j4,j5,j6,buttons\n"


def rows_from(times, joints, buttons):
    return list(zip(times, joints, buttons, strict=True))


@pytest.fixture
def recording(tmp_path):
    times = np.array([5.0, 5.1, 5.3, 5.6])                 # starts at 5 s: only offsets count
    rng = np.random.default_rng(1)
    joints = rng.uniform(-1, 1, (4, 6))
    buttons = [0, DEADMAN, DEADMAN | CUT, 0]
    path = tmp_path / "rec.csv"
    assert write_replay_csv(path, rows_from(times, joints, buttons)) == 4
    return path, times, joints, buttons


def test_write_read_round_trip_is_exact(recording):
    path, times, joints, buttons = recording
    t, q, b = read_replay_csv(path)
    np.testing.assert_array_equal(t, times)
    np.testing.assert_array_equal(q, joints)
    assert b.tolist() == buttons
    assert path.read_text().splitlines()[0] == HEADER.strip()


def test_interpolation_buttons_and_timestamps(recording):
    path, times, joints, buttons = recording
    clock = SimClock(start=100.0)
    m = ReplayMaster(path, clock=clock)
    assert isinstance(m, Master) and m.n_joints == 6 and m.started is None
    offsets = times - times[0]
    m.read()                                                   # time 0 of the file
    assert m.started == 100.0
    for dt in np.linspace(0.0, offsets[-1], 41)[:-1] + 0.0037:   # off the sample instants
        clock.sleep_until(100.0 + dt)
        s = m.read()
        assert s.time == clock.now()
        # independent reference: numpy's per-column linear interpolation
        want = [np.interp(dt, offsets, joints[:, i]) for i in range(6)]
        np.testing.assert_allclose(s.joints, want, atol=1e-12)
        k = np.searchsorted(offsets, dt, side="right") - 1
        assert s.buttons == buttons[k]


def test_first_read_is_time_zero_of_the_file(recording):
    path, _, joints, buttons = recording
    clock = SimClock(start=3.0)
    m = ReplayMaster(path, clock=clock)
    clock.sleep_until(50.0)                    # the clock runs before the first read
    s = m.read()
    np.testing.assert_array_equal(s.joints, joints[0])
    assert s.buttons == buttons[0] and s.time == 50.0


def test_at_a_sample_gives_the_sample(recording):
    path, times, joints, buttons = recording
    clock = SimClock()
    m = ReplayMaster(path, clock=clock)
    m.read()
    clock.sleep_until(times[2] - times[0])
    s = m.read()
    np.testing.assert_allclose(s.joints, joints[2], atol=1e-12)
    assert s.buttons == buttons[2]


def test_after_the_end_the_reading_keeps_its_old_timestamp(recording):
    path, times, joints, buttons = recording
    clock = SimClock(start=10.0)
    m = ReplayMaster(path, clock=clock)
    m.read()
    duration = times[-1] - times[0]
    assert m.duration == pytest.approx(duration) and not m.ended
    for late in (duration, duration + 0.01, duration + 7.0):
        clock.sleep_until(10.0 + late)
        s = m.read()
        np.testing.assert_array_equal(s.joints, joints[-1])
        assert s.buttons == buttons[-1]
        assert s.time == pytest.approx(10.0 + duration)    # stale: the loop sees the end
    assert m.ended


def test_loop_starts_again_and_stays_fresh(recording):
    path, times, joints, _ = recording
    clock = SimClock()
    m = ReplayMaster(path, clock=clock, loop=True)
    m.read()
    duration = times[-1] - times[0]
    offsets = times - times[0]
    for dt in (0.05, 0.25, 0.45):
        clock.sleep_until(2 * duration + dt)
        s = m.read()
        assert s.time == clock.now()
        want = [np.interp(dt, offsets, joints[:, i]) for i in range(6)]
        np.testing.assert_allclose(s.joints, want, atol=1e-9)
    assert not m.ended


def test_single_sample(tmp_path):
    path = tmp_path / "one.csv"
    write_replay_csv(path, [(0.0, np.arange(6.0), DEADMAN)])
    clock = SimClock()
    m = ReplayMaster(path, clock=clock)
    assert m.read().time == 0.0
    clock.sleep_until(1.0)
    s = m.read()
    assert s.time == 0.0 and s.deadman
    looped = ReplayMaster(path, clock=clock, loop=True)
    clock.sleep_until(2.0)
    assert looped.read().time == 2.0


def test_columns_in_any_order_extra_columns_and_blank_lines(tmp_path):
    path = tmp_path / "perm.csv"
    path.write_text("buttons,note,j6,j5,j4,j3,j2,j1,time\n"
                    "2,hello,6,5,4,3,2,1,0.0\n\n"
                    "0,bye,6,5,4,3,2,3,1.0\n")
    t, q, b = read_replay_csv(path)
    np.testing.assert_array_equal(t, [0.0, 1.0])
    np.testing.assert_array_equal(q[0], [1, 2, 3, 4, 5, 6])
    assert b.tolist() == [2, 0]


ROW = "0.0,0,0,0,0,0,0,0\n"


@pytest.mark.parametrize(("text", "match"), [
    ("", r"bad\.csv: the replay file is empty"),
    ("\n  \n", r"bad\.csv: the replay file is empty"),
    (HEADER, r"bad\.csv: the replay file has a header but no samples"),
    ("time,j1,j2,j3,j4,j5,buttons\n0,0,0,0,0,0,0\n", r"bad\.csv:1: the header lacks .*j6"),
    ("0.0,0,0,0,0,0,0,0\n", r"bad\.csv:1: the header lacks the column\(s\) time,j1"),
    ("time,j1,j1,j2,j3,j4,j5,j6,buttons\n0,0,0,0,0,0,0,0,0\n", r":1: .*names j1 more than once"),
    (HEADER + ROW + "0.1,0,0,0,0,0,0\n", r"bad\.csv:3: 7 values for 8 columns"),
    (HEADER + "0.0,0,0,abc,0,0,0,0\n", r"bad\.csv:2: column 'j3' is 'abc', not a number"),
    (HEADER + "zero,0,0,0,0,0,0,0\n", r"bad\.csv:2: column 'time' is 'zero', not a number"),
    (HEADER + "0.0,0,nan,0,0,0,0,0\n", r"bad\.csv:2: column 'j2' is 'nan'; .*finite"),
    (HEADER + "0.0,0,0,0,0,0,inf,0\n", r"bad\.csv:2: column 'j6' is 'inf'; .*finite"),
    (HEADER + "0.0,0,0,0,0,0,0,1.5\n", r"bad\.csv:2: column 'buttons' is '1.5'; .*integer"),
    (HEADER + "0.0,0,0,0,0,0,0,-2\n", r"bad\.csv:2: column 'buttons' is -2; .*>= 0"),
    (HEADER + ROW + "\n" + ROW, r"bad\.csv:4: time 0.0 s does not increase"),
    (HEADER + "1.0,0,0,0,0,0,0,0\n0.5,0,0,0,0,0,0,0\n", r"bad\.csv:3: time 0.5 s does not"),
])
def test_malformed_files_name_file_line_and_fix(tmp_path, text, match):
    path = tmp_path / "bad.csv"
    path.write_text(text)
    with pytest.raises(MasterInputError, match=match) as info:
        ReplayMaster(path, clock=SimClock())
    message = str(info.value)
    assert "\n" not in message
    assert isinstance(info.value, DeviceError) and isinstance(info.value, ValueError)


def test_missing_and_undecodable_files(tmp_path):
    with pytest.raises(MasterInputError, match=r"nope\.csv: cannot read the replay file"):
        ReplayMaster(tmp_path / "nope.csv", clock=SimClock())
    binary = tmp_path / "bin.csv"
    binary.write_bytes(b"\xff\xfe\x00time")
    with pytest.raises(MasterInputError, match=r"bin\.csv: cannot read the replay file"):
        ReplayMaster(binary, clock=SimClock())


@pytest.mark.parametrize(("rows", "match"), [
    ([(0.0, [0.0] * 5, 0)], "6 finite joint"),
    ([(0.0, [0.0] * 5 + [np.nan], 0)], "6 finite joint"),
    ([(0.0, [0.0] * 6, 0), (0.0, [0.0] * 6, 0)], "strictly increasing"),
    ([(0.0, [0.0] * 6, -1)], "integer mask"),
    ([(0.0, [0.0] * 6, 1.5)], "integer mask"),
])
def test_writer_refuses_bad_rows_and_leaves_nothing(tmp_path, rows, match):
    path = tmp_path / "out.csv"
    with pytest.raises(MasterInputError, match=match):
        write_replay_csv(path, rows)
    assert list(tmp_path.iterdir()) == []


def test_writer_accepts_master_states(tmp_path):
    path = tmp_path / "states.csv"
    states = [MasterState(0.5 * k, np.full(6, 0.1 * k), k % 4) for k in range(3)]
    write_replay_csv(path, states)
    t, q, b = read_replay_csv(path)
    np.testing.assert_array_equal(t, [0.0, 0.5, 1.0])
    np.testing.assert_array_equal(q[2], np.full(6, 0.2))
    assert b.tolist() == [0, 1, 2]


finite = st.floats(-10, 10, allow_nan=False)


@given(st.lists(st.tuples(st.floats(1e-3, 10), st.lists(finite, min_size=6, max_size=6),
                          st.integers(0, 15)), min_size=1, max_size=8))
def test_any_written_trajectory_reads_back_and_replays_its_samples(tmp_path_factory, samples):
    path = tmp_path_factory.mktemp("h") / "h.csv"
    times = np.cumsum([s[0] for s in samples])
    joints = np.array([s[1] for s in samples])
    buttons = [s[2] for s in samples]
    write_replay_csv(path, rows_from(times, joints, buttons))
    clock = SimClock()
    m = ReplayMaster(path, clock=clock)
    for k in range(len(samples)):
        clock.sleep_until(float(times[k] - times[0]))
        s = m.read()
        np.testing.assert_allclose(s.joints, joints[k], rtol=0, atol=1e-9)
        assert s.buttons == buttons[k]
