"""The hybrid strategy: switches by master speed, obstacle distance and the MODE button,
and the commanded position is continuous across every switch."""

from __future__ import annotations

import math

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from modelctl.errors import ConfigError
from modelctl.seams import DEADMAN, MODE
from strategies import hybrid
from strategies.hybrid import PP, PS
from strategies.omni_input import omni_u
from strategies.registry import create

HOME = [0.0, -0.6, 0.0, 1.6, 0.0]
DT = 0.01


def run(s, arm, make_master, make_slave, waist, clearance=None, buttons=None,
        others=(0.5, 0.5, 0.0)):
    """Drive ``s`` along the waist trajectory; returns commands, modes, master u."""
    n = len(waist)
    clearance = np.full(n, np.inf) if clearance is None else clearance
    buttons = np.full(n, DEADMAN) if buttons is None else buttons
    sl = make_slave(arm, HOME)
    s.engage(make_master([waist[0], *others]), sl)
    qs, modes, us = [], [], []
    u = np.empty(5)
    for k in range(n):
        sl.clearance = float(clearance[k])
        m = make_master([waist[k], *others], t=k * DT, buttons=int(buttons[k]))
        qs.append(s.command(m, sl, DT).copy())
        sl.q_sent[:] = qs[-1]                 # the guard let it through
        modes.append(s.mode)
        us.append(omni_u(m.joints, u).copy())
    return np.array(qs), modes, np.array(us)


def assert_continuous(s, qs, modes, us, q_first, u_first=None):
    """Each cycle moves at most what its mode allows; a switch cycle does not move."""
    prev = np.array(q_first)
    u_prev = us[0] if u_first is None else u_first
    for k, q in enumerate(qs):
        du = np.abs(us[k] - (us[k - 1] if k else u_prev))
        bound = np.abs(s.gains) * du + 1e-12
        bound[0] = max(bound[0], s.base.speed.max_speed * DT + 1e-12)
        assert np.all(np.abs(q - prev) <= bound), (k, q - prev, bound)
        if k and modes[k] != modes[k - 1]:
            assert np.array_equal(q, prev), (k, "jump at a switch")
        prev = q


def swing_and_return():
    """Still, a fast swing (1.5 rad/s) out to +0.4 rad, held there, back slowly, still."""
    still = np.zeros(20)
    swing = np.linspace(0.0, 0.4, 28)[1:]                 # 0.015 rad per cycle
    hold = np.full(100, 0.4)
    back = np.linspace(0.4, 0.0, 201)[1:]                 # 0.2 rad/s
    return np.concatenate([still, swing, hold, back, np.zeros(50)])


def test_auto_switches_both_ways_without_a_jump(arm, make_master, make_slave):
    s = hybrid.create(arm, {}, "t.toml")
    w = swing_and_return()
    qs, modes, us = run(s, arm, make_master, make_slave, w)
    assert modes[0] == PP and PS in modes and modes[-1] == PP
    first_ps = modes.index(PS)
    last_ps = len(modes) - 1 - modes[::-1].index(PS)
    assert 20 < first_ps < 47 and s.switches == 2
    # in PS the base kept turning while the stylus was held still, out at 0.4 rad (1 s),
    # at the speed of eq. 6.5 for the displacement from where PS began
    assert set(modes[47:147]) == {PS}
    speed = s.base.speed(0.4 - w[first_ps])
    assert qs[146, 0] - qs[46, 0] == pytest.approx(100 * DT * speed, rel=1e-9)
    assert speed > 0.25
    # it ended PS only with the waist back within the return band, slow
    assert abs(w[last_ps + 1] - w[first_ps]) <= 0.1
    assert_continuous(s, qs, modes, us, HOME)
    # after the switch back, PP: moving the waist moves the base with gain k1
    assert qs[-1, 0] == pytest.approx(qs[last_ps, 0] + 1.5 * (w[-1] - w[last_ps + 1]), abs=1e-12)


def test_slow_motion_stays_position_position(arm, make_master, make_slave):
    s = hybrid.create(arm, {}, "t.toml")
    w = np.linspace(0.0, 0.5, 200)                        # 0.25 rad/s
    qs, modes, _ = run(s, arm, make_master, make_slave, w)
    assert set(modes) == {PP}
    assert qs[-1, 0] == pytest.approx(1.5 * 0.5)


def test_near_an_obstacle_it_stays_or_falls_back_to_pp(arm, make_master, make_slave):
    w = swing_and_return()
    n = len(w)
    # between near and far all the time: a fast swing does not enter PS (hysteresis)
    s = hybrid.create(arm, {}, "t.toml")
    _, modes, _ = run(s, arm, make_master, make_slave, w, clearance=np.full(n, 0.06))
    assert set(modes) == {PP}
    # clear, then the clearance drops under `near` while in PS: PP at once, no jump
    s = hybrid.create(arm, {}, "t.toml")
    c = np.full(n, 1.0)
    c[80:] = 0.03
    qs, modes, us = run(s, arm, make_master, make_slave, w, clearance=c)
    assert PS in modes[:80] and set(modes[80:]) == {PP}
    assert_continuous(s, qs, modes, us, HOME)


def test_manual_switching_on_the_mode_button(arm, make_master, make_slave):
    s = hybrid.create(arm, {"switching": "manual"}, "t.toml")
    w = np.concatenate([np.zeros(10), np.linspace(0, 0.3, 30), np.full(60, 0.3),
                        np.linspace(0.3, 0.5, 20)])
    b = np.full(len(w), DEADMAN)
    b[20:70] |= MODE
    qs, modes, us = run(s, arm, make_master, make_slave, w, buttons=b)
    assert modes[:20] == [PP] * 20 and set(modes[20:70]) == {PS} and set(modes[70:]) == {PP}
    assert_continuous(s, qs, modes, us, HOME)
    # the master speed alone never switches in manual mode
    s2 = hybrid.create(arm, {"switching": "manual"}, "t.toml")
    _, modes2, _ = run(s2, arm, make_master, make_slave, swing_and_return())
    assert set(modes2) == {PP}


def test_manual_mode_still_falls_back_near_an_obstacle(arm, make_master, make_slave):
    s = hybrid.create(arm, {"switching": "manual"}, "t.toml")
    w = np.linspace(0, 0.3, 60)
    c = np.full(60, 1.0)
    c[30:] = 0.01
    _, modes, _ = run(s, arm, make_master, make_slave, w, clearance=c,
                      buttons=np.full(60, DEADMAN | MODE))
    assert set(modes[:30]) == {PS} and set(modes[30:]) == {PP}


@settings(max_examples=60)
@given(st.lists(st.tuples(st.floats(-0.03, 0.03), st.floats(-0.02, 0.02),
                          st.floats(-0.02, 0.02), st.sampled_from([0.01, 0.06, 1.0]),
                          st.booleans()), min_size=5, max_size=120),
       st.sampled_from(["auto", "manual"]))
def test_continuous_across_every_switch(arm, make_master, make_slave, steps, switching):
    """Random master trajectories (waist, shoulder, elbow steps per cycle), clearance and
    MODE presses: the per-cycle change is bounded by the mode's motion, zero at a switch."""
    s = hybrid.create(arm, {"switching": switching}, "t.toml")
    sl = make_slave(arm, HOME)
    th = np.array([0.0, 0.6, 0.5, 0.0])
    s.engage(make_master(th), sl)
    qs, modes, us = [], [], []
    u = np.empty(5)
    u_first = omni_u(make_master(th).joints, np.empty(5))
    for dw, d2, d3, c, mode in steps:
        th = th + np.array([dw, d2, d3, 0.0])
        sl.clearance = c
        m = make_master(th, buttons=DEADMAN | (MODE if mode else 0))
        qs.append(s.command(m, sl, DT).copy())
        if c > 0.02:                          # the guard lets it through unless very near
            sl.q_sent[:] = qs[-1]
        modes.append(s.mode)
        us.append(omni_u(m.joints, u).copy())
    assert_continuous(s, qs, modes, np.array(us), HOME, u_first)


def test_master_speed_estimate_is_filtered(arm):
    from strategies.master_speed import FilteredSpeed
    f = FilteredSpeed(0.05)
    f.reset(0.0)
    beta = 1 - math.exp(-DT / 0.05)
    assert f.step(0.01, DT) == pytest.approx(beta * 1.0)          # 1 rad/s raw, filtered
    for k in range(2, 200):
        v = f.step(0.01 * k, DT)
    assert v == pytest.approx(1.0, rel=1e-6)
    assert f.step(0.01 * 199, DT) == pytest.approx((1 - beta) * 1.0)   # a repeated reading
    held = f.value
    assert f.step(float("nan"), DT) == abs(held)                       # a bad one: skipped
    assert f.step(0.01 * 199, DT) == pytest.approx((1 - beta) * held)


@pytest.mark.parametrize("params, fragment", [
    ({"switching": "joystick"}, "switching = 'joystick' is unknown"),
    ({"speed_on": 0.1, "speed_off": 0.2}, "speed_off = 0.2 must be less than speed_on = 0.1"),
    ({"near": 0.1, "far": 0.05}, "near = 0.1 must be less than far = 0.05"),
    ({"speed_filter": 0}, "speed_filter = 0.0 must be a positive"),
    ({"gains": [0, -1, 0, -1, -1]}, "gains[0] = 0"),
    ({"return_band": -1}, "return_band = -1.0 must be at least 0.0"),
    ({"mode": "x"}, "unknown key(s) mode"),
])
def test_bad_parameters_are_one_line(arm, params, fragment):
    with pytest.raises(ConfigError) as exc:
        create("hybrid", arm, params, "arm.teleop.toml")
    msg = str(exc.value)
    assert fragment in msg and "arm.teleop.toml: [strategy.hybrid]" in msg and "\n" not in msg


def test_mode_held_at_engage_switches_on_the_first_cycle_without_a_jump(arm, make_master,
                                                                        make_slave):
    """Found by the property test: a switch before any command must continue from the
    engaged configuration, not from an unset command array."""
    s = hybrid.create(arm, {"switching": "manual"}, "t.toml")
    sl = make_slave(arm, HOME)
    s.engage(make_master([0.0, 0.6, 0.5, 0.0]), sl)
    q = s.command(make_master([0.0, 0.6, 0.5, 0.0], buttons=DEADMAN | MODE), sl, DT)
    assert s.mode == PS and q.tolist() == HOME
