"""Eq. 6.5, the speed function, and erratum E7 (the reading of its brackets)."""

from __future__ import annotations

import math

import numpy as np
import pytest
from hypothesis import given
from hypothesis import strategies as st

from strategies.speed import A, B, SpeedFunction, exponent, figure_6_1

C = math.log(500.0) / math.log(3.10)


def reading_a(vmax, dmax, d):
    """The reading taken (E7): atan((2π|Δ|/|Δmax|)^c / b) / (π/2)."""
    return vmax * math.atan((2 * math.pi * abs(d) / abs(dmax)) ** C / B) / (math.pi / 2) \
        * np.sign(d)


def reading_b(vmax, dmax, d):
    """(2π/|Δmax|)·|Δ|^c / b inside the atan."""
    return vmax * math.atan(2 * math.pi / abs(dmax) * abs(d) ** C / B) / (math.pi / 2) \
        * np.sign(d)


def reading_c(vmax, dmax, d):
    """atan(2π|Δ|/|Δmax|)^c / b."""
    return vmax * math.atan(2 * math.pi * abs(d) / abs(dmax)) ** C / B / (math.pi / 2) \
        * np.sign(d)


def reading_d(vmax, dmax, d):
    """atan((2π|Δ|/|Δmax|)^c) / b."""
    return vmax * math.atan((2 * math.pi * abs(d) / abs(dmax)) ** C) / B / (math.pi / 2) \
        * np.sign(d)


def test_exponent():
    assert exponent() == pytest.approx(5.492837635, abs=1e-9)
    assert exponent(500.0, 3.10) == C


def test_hand_computed_values():
    f = SpeedFunction(0.315, 0.5)
    # Δ = 0.25: x = 2π·0.25/0.5 = π, π^c / 500 = 537.98/500 = 1.07595, atan → 0.82198, ·2/π·0.315
    x = math.pi ** 5.492837635093166 / 500.0
    assert x == pytest.approx(1.07595, abs=1e-5)
    assert f(0.25) == pytest.approx(0.315 * math.atan(x) / (math.pi / 2), rel=1e-12)
    assert f(0.25) == pytest.approx(0.16484, abs=1e-5)
    assert f(-0.25) == -f(0.25)
    assert f(0.0) == 0.0
    assert f(0.5) == pytest.approx(0.315 * 0.98686, abs=1e-5)
    assert f(f.half_speed_displacement()) == pytest.approx(0.315 / 2, rel=1e-12)
    assert f.half_speed_displacement() == pytest.approx(3.10 * 0.5 / (2 * math.pi))


@given(st.floats(0.05, 2.0), st.floats(0.05, 3.0), st.floats(-10.0, 10.0))
def test_the_code_is_reading_a(vmax, dmax, d):
    assert SpeedFunction(vmax, dmax)(d) == pytest.approx(reading_a(vmax, dmax, d), abs=1e-15,
                                                         rel=1e-12)


@pytest.mark.parametrize("dmax", [0.1, 0.5, 0.96, 2.0])
def test_reading_a_is_a_smooth_s_curve_from_0_to_the_maximum(dmax):
    vmax = 0.315
    f = SpeedFunction(vmax, dmax)
    d = np.linspace(-3 * dmax, 3 * dmax, 6001)
    v = np.array([f(float(x)) for x in d])
    assert f(0.0) == 0.0
    assert np.all(np.diff(v) >= 0) and np.all(np.diff(v[3000:]) > 0)   # monotone
    assert np.all(np.abs(v) < vmax)                                    # bounded
    assert np.allclose(v, -v[::-1])                                    # odd
    # "for a small maximum displacement the function does not reach its maximum
    # velocity but gets very close": 98.7 % at Δmax, whatever Δmax is
    assert 0.98 < f(dmax) / vmax < 0.99
    # S-curve: flat at 0 (slope → 0), steepest near Δmax/2, flat again beyond Δmax
    h = 1e-4 * dmax
    assert f(h) / h < 1e-12 * vmax / dmax
    slope = np.gradient(v, d)
    peak = abs(d[int(np.argmax(slope))])
    assert 0.3 * dmax < peak < 0.6 * dmax
    # smooth: the slope has no jumps (its changes shrink with the grid step)
    assert np.max(np.abs(np.diff(slope))) < 0.02 * np.max(slope)


def test_the_other_readings_fail():
    """E7: the readings (b), (c), (d) of the printed brackets do not approach θ̇max."""
    vmax = 1.0
    for dmax in (0.1, 0.5, 0.96):
        assert reading_a(vmax, dmax, dmax) == pytest.approx(0.98686, abs=1e-5)
        # (b) depends on the unit of the angle: tiny in rad at these Δmax
        assert reading_b(vmax, dmax, dmax) < 0.01
        # (c) and (d) are capped far below θ̇max even for huge displacements
        assert reading_c(vmax, dmax, 100 * dmax) < 0.016
        assert reading_d(vmax, dmax, 100 * dmax) <= 0.002 + 1e-12
    # (b) is not scale free: doubling Δmax changes f(Δmax)/θ̇max by 2^(c-1)
    r = reading_b(1, 1.0, 1.0) / reading_b(1, 0.5, 0.5)
    assert r == pytest.approx(2 ** (C - 1), rel=1e-3)


def test_figure_6_1():
    x, v = figure_6_1(max_speed=2.0, max_displacement=0.5, n=101)
    assert x.shape == v.shape == (101,)
    assert x[0] == pytest.approx(-0.75) and x[-1] == pytest.approx(0.75)
    assert v[50] == 0.0 and v[-1] == pytest.approx(2.0 * reading_a(1, 0.5, 0.75))


@pytest.mark.parametrize("args", [(0.0, 1.0), (1.0, 0.0), (1.0, 1.0, 1.0), (1.0, 1.0, 500, 1)])
def test_bad_parameters(args):
    with pytest.raises(ValueError):
        SpeedFunction(*args)


def test_the_thesis_constants():
    assert (B, A) == (500.0, 3.10)
