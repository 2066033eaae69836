"""The compliant hand: its exact step against a fine numerical integration of the same
equations, its rest without force, what it does when a force is felt, and its bounds."""

from __future__ import annotations

import math

import numpy as np
import pytest
from hypothesis import given
from hypothesis import strategies as st

from modelctl.operator.hand import MAX_DISPLACEMENT, CompliantHand
from modelctl.operator.skill import OperatorSkill


def _integrate(k: float, b: float, m: float, x0: float, v0: float, u: float, dt: float,
               n: int = 4000) -> tuple[float, float]:
    """m x'' + b x' + k (x - u) = 0 over dt by classical Runge-Kutta (independent of the
    closed forms under test)."""
    h = dt / n
    x, v = x0, v0

    def acc(x: float, v: float) -> float:
        return (-b * v - k * (x - u)) / m

    for _ in range(n):
        k1x, k1v = v, acc(x, v)
        k2x, k2v = v + 0.5 * h * k1v, acc(x + 0.5 * h * k1x, v + 0.5 * h * k1v)
        k3x, k3v = v + 0.5 * h * k2v, acc(x + 0.5 * h * k2x, v + 0.5 * h * k2v)
        k4x, k4v = v + h * k3v, acc(x + h * k3x, v + h * k3v)
        x += h / 6 * (k1x + 2 * k2x + 2 * k3x + k4x)
        v += h / 6 * (k1v + 2 * k2v + 2 * k3v + k4v)
    return x, v


@given(k=st.floats(20.0, 2000.0), b=st.floats(0.5, 80.0), m=st.floats(0.05, 1.0),
       y0=st.floats(-0.01, 0.01), v0=st.floats(-0.2, 0.2), dt=st.floats(1e-4, 0.05))
def test_the_transition_is_the_exact_solution(k, b, m, y0, v0, dt) -> None:
    """Under-, critically and over-damped alike (ζ spans about 0.01 … 20)."""
    hand = CompliantHand(stiffness=k, damping=b, mass=m)
    a, bb, c, d = hand._transition(dt)
    x, v = _integrate(k, b, m, y0, v0, 0.0, dt)
    assert a * y0 + bb * v0 == pytest.approx(x, abs=1e-9)
    assert c * y0 + d * v0 == pytest.approx(v, abs=1e-7 + 1e-6 * abs(v))


def test_a_steady_force_settles_at_its_spring_displacement_when_the_person_holds() -> None:
    """Felt only after the reaction time: before it, x follows the spring alone; the
    grasp's resonance is the documented 6.2 Hz, ζ 0.52."""
    hand = CompliantHand(reaction_time=10.0)          # never reacts within this test
    assert hand.omega / (2 * math.pi) == pytest.approx(6.16, abs=0.01)
    assert hand.zeta == pytest.approx(0.516, abs=0.001)
    f = np.array([0.0, 1.5, 0.0])
    P = (0.0, 0.0, 0.0)
    for i in range(3001):
        x = hand.step(i * 0.001, f, P)
    assert x == pytest.approx([0.0, 1.5 / 300.0, 0.0], abs=1e-7)


def test_without_force_the_hand_stays_at_the_intent() -> None:
    hand = CompliantHand()
    for i in range(500):
        x = hand.step(i * 0.002, np.zeros(3), (0.01 * i, 0.0, 0.0))
        assert not x.any()


def test_a_sustained_push_is_given_way_to_and_released_after() -> None:
    """After the reaction time the stylus moves on along the force (beyond F/k), at about
    F / (k · YIELD); once the force stops, it returns to the intent."""
    hand = CompliantHand()
    f = np.array([1.0, 0.0, 0.0])
    t, P = 0.0, (0.0, 0.0, 0.0)
    while t < 1.2:
        hand.step(t, f, P)
        t += 0.001
    x = hand.x[0]
    assert x > 3 * (1.0 / 300.0)                   # pushed further than the spring alone
    assert 0.0 <= hand.x[1] == hand.x[2] == 0.0    # only along the force
    while t < 4.0:
        hand.step(t, np.zeros(3), P)
        t += 0.001
    assert abs(hand.x[0]) < 0.05 * x


def test_the_person_stops_pushing_into_a_force_they_feel() -> None:
    """The intent advances into the force at 20 mm/s. At the hold force (2 N) the stylus
    advances no more (it gives way instead); under a light touch (0.4 N) it goes on,
    slower than the intent."""
    def advance(force: float) -> float:
        hand = CompliantHand(reaction_time=0.0)
        f = np.array([force, 0.0, 0.0])
        start = 0.0
        for i in range(701):
            t = i * 0.001
            intent = (-0.02 * t, 0.0, 0.0)          # into the force (which points +x)
            x = hand.step(t, f, intent)
            if i == 200:
                start = intent[0] + x[0]
        return (intent[0] + x[0]) - start           # how far the stylus went in 0.5 s

    free = -0.02 * 0.5
    assert advance(2.0) > -0.0005                   # stopped by 2 N (the default hold)
    light = advance(0.4)
    assert 0.3 * free > light > 0.9 * free          # slowed, not stopped


def test_the_displacement_is_bounded_and_a_paused_clock_restarts_at_rest() -> None:
    hand = CompliantHand()
    f = np.array([0.0, 0.0, 50.0])
    for i in range(20000):
        x = hand.step(i * 0.001, f, (0.0, 0.0, 0.0))
        assert np.linalg.norm(x) <= MAX_DISPLACEMENT + 1e-12
    x = hand.step(100.0, f, (0.0, 0.0, 0.0))        # 80 s later: a paused clock
    assert not x.any()


def test_bad_parameters_and_the_skill() -> None:
    for kw in ({"stiffness": 0.0}, {"damping": -1.0}, {"mass": float("nan")},
               {"reaction_time": -0.1}, {"hold": 0.0}):
        with pytest.raises(ValueError, match="hand"):
            CompliantHand(**kw)
    skill = OperatorSkill(hand_stiffness=500.0, reaction_time=0.3)
    hand = CompliantHand.from_skill(skill)
    assert (hand.k, hand.reaction_time, hand.hold) == (500.0, 0.3, skill.hand_hold)
    # people drawn for a study differ in skill but not in the grasp
    drawn = skill.varied(np.random.default_rng(3))
    assert drawn.hand_stiffness == 500.0 and drawn.reaction_time != 0.3
