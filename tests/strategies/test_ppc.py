"""PPC (eq. 6.2-6.3) with clutching, against hand-computed values."""

from __future__ import annotations

import math

import numpy as np
import pytest
from hypothesis import given
from hypothesis import strategies as st

from modelctl.errors import ConfigError
from strategies import ppc
from strategies.registry import create

HOME = [0.0, -0.6, 0.0, 1.6, 0.0]


def test_clutched_command_by_hand(arm, make_master, make_slave):
    s = ppc.create(arm, {"gains": [2.0, -1.0, 0.0, -0.5, 1.0]}, "t.toml")
    sl = make_slave(arm, HOME)
    s.engage(make_master([0.1, 0.5, 0.4, 0.2]), sl)
    q = s.command(make_master([0.3, 0.6, 0.7, -0.1]), sl, 0.01)
    # Δu = (0.2, 0.1, 0, (0.7-0.6) - (0.4-0.5) = 0.2, -0.3)
    assert q.tolist() == pytest.approx([0.4, -0.7, 0.0, 1.5, -0.3])


def test_equals_eq_6_2_plus_the_engage_offset(arm, make_master, make_slave):
    """q = K u + c with c = q_engage - K u_engage (eq. 6.2 with a clutch offset)."""
    s = ppc.create(arm, {}, "t.toml")
    K = np.array(ppc.DEFAULT_GAINS)
    th0 = [0.05, 0.6, 0.55, 0.1]
    sl = make_slave(arm, HOME)
    s.engage(make_master(th0), sl)
    u = lambda t: np.array([t[0], t[1], 0, t[2] - t[1] - math.pi / 2, t[3]])  # noqa: E731
    c = np.array(HOME) - K * u(th0)
    th = [0.2, 0.7, 0.5, -0.2]
    assert s.command(make_master(th), sl, 0.01) == pytest.approx(K * u(th) + c)


def test_engaging_does_not_move_the_arm(arm, make_master, make_slave):
    s = ppc.create(arm, {}, "t.toml")
    sl = make_slave(arm, HOME)
    m = make_master([0.4, 1.2, 0.9, 1.0])
    s.engage(m, sl)
    assert s.command(m, sl, 0.01).tolist() == HOME


def test_reclutching_resumes_without_a_jump(arm, make_master, make_slave):
    s = ppc.create(arm, {}, "t.toml")
    sl = make_slave(arm, HOME)
    s.engage(make_master([0.0, 0.5, 0.5, 0.0]), sl)
    q = s.command(make_master([0.5, 0.5, 0.5, 0.0]), sl, 0.01).copy()   # base +0.75
    # release, re-centre the stylus, engage again from where the arm is
    sl2 = make_slave(arm, q)
    s.engage(make_master([-0.4, 0.9, 0.7, 0.0]), sl2)
    assert s.command(make_master([-0.4, 0.9, 0.7, 0.0]), sl2, 0.01).tolist() == q.tolist()
    q2 = s.command(make_master([0.1, 0.9, 0.7, 0.0]), sl2, 0.01)
    assert q2[0] == pytest.approx(1.5)        # two clutches: 1.5 rad of base from 2 × 0.5


def test_joint_3_holds_its_engage_value(arm, make_master, make_slave):
    s = ppc.create(arm, {}, "t.toml")
    sl = make_slave(arm, [0.0, -0.6, 0.4, 1.6, 0.0])
    s.engage(make_master([0.0, 0.5, 0.5, 0.0]), sl)
    assert s.command(make_master([0.3, 0.9, 0.2, 1.0]), sl, 0.01)[2] == 0.4


@given(st.lists(st.floats(-3.0, 3.0), min_size=4, max_size=4))
def test_commands_are_clamped_to_the_slave_limits(arm, make_master, make_slave, joints):
    master, slave = make_master, make_slave
    s = ppc.create(arm, {"gains": [5.0, -5.0, 0.0, -5.0, 5.0]}, "t.toml")
    sl = slave(arm, HOME)
    s.engage(master([0, 0.5, 0.5, 0]), sl)
    q = s.command(master(joints), sl, 0.01)
    assert np.all(q >= sl.lower) and np.all(q <= sl.upper)


def test_the_command_array_is_reused(arm, make_master, make_slave):
    s = ppc.create(arm, {}, "t.toml")
    sl = make_slave(arm, HOME)
    s.engage(make_master([0, 0.5, 0.5, 0]), sl)
    a = s.command(make_master([0.1, 0.5, 0.5, 0]), sl, 0.01)
    assert s.command(make_master([0.2, 0.5, 0.5, 0]), sl, 0.01) is a


def test_before_engage_it_holds(arm, make_master, make_slave):
    s = ppc.create(arm, {}, "t.toml")
    sl = make_slave(arm, HOME)
    assert s.command(make_master([0.5, 1, 1, 1]), sl, 0.01).tolist() == HOME


def test_the_registry_builds_it(arm):
    s = create("ppc", arm, {"gains": [1, -1, 0, -1, -1]}, "x.toml")
    assert s.name == "ppc" and s.gains.tolist() == [1, -1, 0, -1, -1]


@pytest.mark.parametrize("params, fragment", [
    ({"gains": [1, 2]}, "gains = [1, 2] must be a list of 5 finite numbers"),
    ({"gains": "big"}, "must be a list of 5"),
    ({"gain": [1, 2, 3, 4, 5]}, "unknown key(s) gain"),
])
def test_bad_parameters_are_one_line(arm, params, fragment):
    with pytest.raises(ConfigError) as exc:
        create("ppc", arm, params, "arm.teleop.toml")
    msg = str(exc.value)
    assert fragment in msg and "arm.teleop.toml: [strategy.ppc]" in msg and "\n" not in msg


def test_another_arm_is_refused(omni_model):
    with pytest.raises(ConfigError, match="has 6 joints"):
        create("ppc", omni_model, {}, "x.toml")


def test_a_master_without_enough_joints_is_refused(arm, make_slave):
    from modelctl.seams import MasterState
    s = ppc.create(arm, {}, "t.toml")
    with pytest.raises(ConfigError, match="at least 4 joints"):
        s.engage(MasterState(0.0, np.zeros(3), 2), make_slave(arm, HOME))


def test_engaging_on_a_non_finite_reading_is_refused(arm, make_master, make_slave):
    from modelctl.errors import InputError
    s = ppc.create(arm, {}, "t.toml")
    with pytest.raises(InputError, match="non-finite"):
        s.engage(make_master([0.0, float("nan"), 0.5, 0.0]), make_slave(arm, HOME))
    with pytest.raises(InputError, match="non-finite"):
        s.engage(make_master([0.0, 0.5, 0.5, 0.0]), make_slave(arm, [np.inf, 0, 0, 0, 0]))
