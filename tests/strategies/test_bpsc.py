"""BPSC (eq. 6.5 on the base, PPC on joints 2-5) against hand-computed values."""

from __future__ import annotations

import math

import pytest

from modelctl.errors import ConfigError
from strategies import bpsc
from strategies.registry import create

HOME = [0.2, -0.6, 0.0, 1.6, 0.0]
C = math.log(500.0) / math.log(3.10)


def f(vmax, dmax, d):
    return math.copysign(vmax * math.atan((2 * math.pi * abs(d) / dmax) ** C / 500.0)
                         / (math.pi / 2), d)


def test_base_integrates_the_speed_of_eq_6_5(arm, make_master, make_slave):
    s = bpsc.create(arm, {"max_speed": 0.3, "max_displacement": 0.4}, "t.toml")
    sl = make_slave(arm, HOME)
    s.engage(make_master([0.1, 0.5, 0.5, 0.0]), sl)
    dt = 0.01
    for _ in range(50):
        q = s.command(make_master([0.3, 0.5, 0.5, 0.0]), sl, dt)
    assert q[0] == pytest.approx(0.2 + 50 * dt * f(0.3, 0.4, 0.2), rel=1e-12)
    assert q[1:].tolist() == pytest.approx(HOME[1:])      # joints 2-5 did not move
    # joints 2-5 follow as PPC: the shoulder up by 0.1 → q2 - 0.1
    q = s.command(make_master([0.3, 0.6, 0.6, 0.0]), sl, dt)
    assert q[1] == pytest.approx(-0.7) and q[3] == pytest.approx(1.6)


def test_the_stylus_back_at_the_engage_angle_stops_the_base(arm, make_master, make_slave):
    s = bpsc.create(arm, {}, "t.toml")
    sl = make_slave(arm, HOME)
    s.engage(make_master([-0.2, 0.5, 0.5, 0.0]), sl)
    for _ in range(20):
        q1 = s.command(make_master([0.2, 0.5, 0.5, 0.0]), sl, 0.01)[0]
    assert q1 > 0.2
    assert s.command(make_master([-0.2, 0.5, 0.5, 0.0]), sl, 0.01)[0] == q1


def test_direction_and_speed_limit(arm, make_master, make_slave):
    s = bpsc.create(arm, {"gains": [-1, -1, 0, -1, -1]}, "t.toml")
    sl = make_slave(arm, HOME)
    s.engage(make_master([0.0, 0.5, 0.5, 0.0]), sl)
    q1 = s.command(make_master([0.9, 0.5, 0.5, 0.0]), sl, 0.01)[0]
    assert 0.2 - 0.01 * 0.315 < q1 < 0.2            # turns the other way, below θ̇max


def test_the_integrator_does_not_wind_up_at_the_limit(arm, make_master, make_slave):
    s = bpsc.create(arm, {}, "t.toml")
    sl = make_slave(arm, [3.0, -0.6, 0.0, 1.6, 0.0])
    s.engage(make_master([0.0, 0.5, 0.5, 0.0]), sl)
    for _ in range(500):                              # 5 s at full speed toward +π
        q1 = s.command(make_master([0.9, 0.5, 0.5, 0.0]), sl, 0.01)[0]
    assert q1 == sl.upper[0]
    q1 = s.command(make_master([-0.9, 0.5, 0.5, 0.0]), sl, 0.01)[0]
    assert q1 < sl.upper[0]                           # leaves the limit at once


def test_engage_recaptures_the_base(arm, make_master, make_slave):
    s = bpsc.create(arm, {}, "t.toml")
    s.engage(make_master([0.0, 0.5, 0.5, 0.0]), make_slave(arm, HOME))
    s.command(make_master([0.5, 0.5, 0.5, 0.0]), make_slave(arm, HOME), 0.01)
    sl = make_slave(arm, [1.0, -0.6, 0.0, 1.6, 0.0])
    s.engage(make_master([0.5, 0.5, 0.5, 0.0]), sl)
    assert s.command(make_master([0.5, 0.5, 0.5, 0.0]), sl, 0.01)[0] == 1.0


def test_defaults(arm):
    s = create("bpsc", arm, {}, "t.toml")
    assert s.base.speed.max_speed == pytest.approx(0.75 * 0.42)
    assert s.base.speed.max_displacement == 0.5
    assert s.gains.tolist() == [1.0, -1.0, 0.0, -1.0, -1.0]


@pytest.mark.parametrize("params, fragment", [
    ({"gains": [0.5, -1, 0, -1, -1]}, "gains[0] = 0.5 must be 1 or -1"),
    ({"max_speed": 0.5}, "max_speed = 0.5 exceeds the joint1 velocity limit 0.42"),
    ({"max_speed": -1}, "must be a positive finite number"),
    ({"max_displacement": 0}, "max_displacement = 0.0 must be a positive"),
    ({"b": 1.0}, "both must be greater than 1"),
    ({"speed": 1}, "unknown key(s) speed"),
    ({"max_lead": 0}, "max_lead = 0.0 must be a positive"),
])
def test_bad_parameters_are_one_line(arm, params, fragment):
    with pytest.raises(ConfigError) as exc:
        create("bpsc", arm, params, "arm.teleop.toml")
    msg = str(exc.value)
    assert fragment in msg and "arm.teleop.toml: [strategy.bpsc]" in msg and "\n" not in msg


def test_the_command_stops_running_ahead_while_the_guard_holds(arm, make_master, make_slave):
    s = bpsc.create(arm, {"max_lead": 0.2}, "t.toml")
    sl = make_slave(arm, HOME)                       # q_sent never changes: held
    s.engage(make_master([0.0, 0.5, 0.5, 0.0]), sl)
    for _ in range(300):                             # 3 s at full speed
        q1 = s.command(make_master([0.9, 0.5, 0.5, 0.0]), sl, 0.01)[0]
    assert q1 == pytest.approx(0.2 + 0.2)
    back = s.command(make_master([-0.9, 0.5, 0.5, 0.0]), sl, 0.01)[0]
    assert q1 - 0.01 * 0.315 < back < q1             # turns back at once, no jump
    # the guard lets the arm follow: the window moves with q_sent, no step bigger than θ̇max·dt
    s.engage(make_master([0.0, 0.5, 0.5, 0.0]), sl)
    prev = sl.q_sent[0]
    for _ in range(300):
        q1 = s.command(make_master([0.9, 0.5, 0.5, 0.0]), sl, 0.01)[0]
        assert 0 <= q1 - prev <= 0.01 * 0.315 + 1e-12
        sl.q_sent[0] = prev = q1
    assert q1 > 0.2 + 0.8


def test_a_non_finite_waist_reading_leaves_the_base_where_it_is(arm, make_master, make_slave):
    s = bpsc.create(arm, {}, "t.toml")
    sl = make_slave(arm, HOME)
    s.engage(make_master([0.0, 0.5, 0.5, 0.0]), sl)
    q1 = s.command(make_master([0.5, 0.5, 0.5, 0.0]), sl, 0.01)[0]
    q = s.command(make_master([float("nan"), 0.5, 0.5, 0.0]), sl, 0.01)
    assert q[0] == q1                               # (the guard holds the NaN joints anyway)
    assert s.command(make_master([0.5, 0.5, 0.5, 0.0]), sl, 0.01)[0] > q1
