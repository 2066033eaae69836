"""Input smoothing (thesis §7): eq. 7.1-7.3 per joint, against hand-computed values."""

from __future__ import annotations

import math

import numpy as np
import pytest
from hypothesis import given
from hypothesis import strategies as st

from modelctl.errors import ConfigError
from modelctl.smoothing import (
    EWMA,
    THESIS_ALPHA,
    ramp_lag,
    step_settling_time,
    step_time_constant,
)


def test_hand_computed_values():
    f = EWMA([0.5, 0.25])
    f.reset(np.array([0.0, 4.0]))
    assert f.step(np.array([1.0, 0.0])).tolist() == [0.5, 3.0]
    assert f.step(np.array([1.0, 0.0])).tolist() == [0.75, 2.25]
    assert f(np.array([-1.0, 4.0])).tolist() == [-0.125, 2.6875]


def test_thesis_alphas_one_step():
    f = EWMA(THESIS_ALPHA)
    f.reset(np.zeros(5))
    q = f.step(np.array([1.0, 1.0, 0.7, 1.0, 1.0]))
    assert q.tolist() == pytest.approx([0.02, 0.05, 0.7, 0.05, 0.05])


def _printed_7_2(q, u, a):
    """Eq. 7.2 with A, B of eq. 7.3 exactly as printed (A33 = B33 = 0)."""
    B = np.diag([a[0], a[1], 0.0, a[3], a[4]])
    A = np.diag([1 - a[0], 1 - a[1], 0.0, 1 - a[3], 1 - a[4]])
    return A @ q + B @ u


@given(st.lists(st.floats(-3, 3), min_size=5, max_size=5),
       st.lists(st.floats(-3, 3), min_size=5, max_size=5))
def test_7_2_as_printed_is_7_1_except_that_joint_3_is_forced_to_0(q0, u):
    q0, u = np.array(q0), np.array(u)
    printed = _printed_7_2(q0, u, THESIS_ALPHA)
    f = EWMA(THESIS_ALPHA)
    f.reset(q0)
    ours = f.step(u).copy()
    for j in (0, 1, 3, 4):   # eq. 7.1 per joint: y' = (1 - α) y + α x
        a = THESIS_ALPHA[j]
        assert printed[j] == pytest.approx((1 - a) * q0[j] + a * u[j], abs=1e-12)
        assert ours[j] == pytest.approx(printed[j], abs=1e-12)
    assert printed[2] == 0.0            # whatever q3 and û3 are: not an EWMA at all
    assert ours[2] == u[2]              # α3 = 1: pass-through
    u[2] = 0.0                          # the thesis's strategy sends û3 = 0 ...
    f.reset(q0)
    assert f.step(u)[2] == _printed_7_2(q0, u, THESIS_ALPHA)[2] == 0.0   # ... so both agree


def test_step_and_ramp_lag_of_the_discrete_filter():
    dt = 0.01
    for a in (0.02, 0.05):
        f = EWMA([a])
        f.reset(np.zeros(1))
        tau = step_time_constant(a, dt)
        n = round(tau / dt)
        ys = [float(f.step(np.ones(1))[0]) for _ in range(400)]
        # y_n = 1 - (1-α)^n, 63 % at τ = -dt / ln(1-α)
        assert ys[9] == pytest.approx(1 - (1 - a) ** 10, abs=1e-12)
        assert ys[n - 2] < 1 - math.exp(-1) < ys[n]
        n95 = step_settling_time(a, dt) / dt
        assert ys[math.floor(n95) - 1] < 0.95 <= ys[math.ceil(n95) - 1]
        # ramp: the error settles at v·dt·(1-α)/α
        f.reset(np.zeros(1))
        v = 0.3
        for k in range(1, 2000):
            y = float(f.step(np.array([v * k * dt]))[0])
        assert (v * 1999 * dt - y) / v == pytest.approx(ramp_lag(a, dt), rel=1e-9)
    assert step_time_constant(0.02, dt) == pytest.approx(0.4950, abs=1e-4)
    assert step_time_constant(0.05, dt) == pytest.approx(0.1950, abs=1e-4)
    assert ramp_lag(0.02, dt) == pytest.approx(0.49)
    assert ramp_lag(0.05, dt) == pytest.approx(0.19)
    assert step_settling_time(0.02, dt) == pytest.approx(1.483, abs=1e-3)
    assert step_settling_time(0.05, dt) == pytest.approx(0.584, abs=1e-3)


def test_state_is_kept_in_place_and_reset_at_engage():
    f = EWMA(THESIS_ALPHA)
    q = np.array([0.1, -0.5, 0.0, 1.5, 0.2])
    f.reset(q)
    out = f.step(q)
    assert out is f.state and f.step(q) is out       # the same array: no allocation
    assert out.tolist() == pytest.approx(q.tolist())  # engaged at q: nothing moves
    f.reset(np.zeros(5))
    assert f.state.tolist() == [0.0] * 5


def test_step_before_reset_is_refused():
    with pytest.raises(RuntimeError, match="reset"):
        EWMA([0.5]).step(np.zeros(1))


@pytest.mark.parametrize("alpha", [[0.0], [1.5], [float("nan")], []])
def test_bad_alpha(alpha):
    with pytest.raises(ValueError):
        EWMA(alpha)


def test_from_settings():
    assert EWMA.from_settings({}, 5).alpha.tolist() == list(THESIS_ALPHA)
    assert EWMA.from_settings({"alpha": [1, 0.5]}, 2).alpha.tolist() == [1.0, 0.5]


@pytest.mark.parametrize("table, fragment", [
    ({"alpha": [0.1, 0.2]}, "list of 5 numbers in (0, 1]"),
    ({"alpha": [0.1, 0.2, 0.0, 0.1, 0.1]}, "list of 5 numbers"),
    ({"alpha": "fast"}, "list of 5"),
    ({"alpha": [0.1] * 5, "beta": 1}, "unknown key(s) beta"),
])
def test_bad_settings_are_one_line(table, fragment):
    with pytest.raises(ConfigError) as exc:
        EWMA.from_settings(table, 5, "arm.teleop.toml")
    msg = str(exc.value)
    assert fragment in msg and "arm.teleop.toml: [smoothing]" in msg and "\n" not in msg


def test_missing_alpha_for_another_arm():
    with pytest.raises(ConfigError, match="arm has 6 joints"):
        EWMA.from_settings({}, 6)
