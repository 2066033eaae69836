"""The central promise, as properties: nothing that leaves the guard is unsafe.

For any previous safe configuration and any commanded vector (near or far, huge, NaN,
infinite, wrongly sized), the configuration the guard returns satisfies every rule when
judged by an independent checker (DH frames from elementary motions, brute-force sphere
distances) and is free of collisions between the URDF's exact collision geometries. With
the QP layer off and on.
"""

from __future__ import annotations

import numpy as np
import pytest
from hypothesis import assume, given, settings
from hypothesis import strategies as st

from modelctl.safety.verdict import Status

DT = 0.01
finite = st.floats(-1e6, 1e6, allow_nan=False)
wild = st.one_of(finite, st.just(np.nan), st.just(np.inf), st.just(-np.inf),
                 st.floats(-1e300, 1e300), st.just(1e308))


def _start(arm, guard, independent, spheres, data) -> np.ndarray:
    """A previous configuration that the guard itself considers safe."""
    q = np.array(data.draw(st.tuples(*[st.floats(lo + 0.02, hi - 0.02)
                                       for lo, hi in zip(arm.lower, arm.upper, strict=True)])))
    guard.check(q, q, DT)
    assume(guard.verdict.status is Status.ACCEPTED)
    return q


def _assert_safe(out, q_prev, arm, arm_config, spheres, independent, geometry):
    s = arm_config.safety
    problems = independent.violations(out, q_prev, DT, arm, spheres, s.table.z_min,
                                      s.limits.margin, spheres.buffer)
    assert problems == [], problems
    assert not geometry.collides(out)


@pytest.fixture(scope="module")
def geometry(arm, independent):
    return independent.GeometryCheck(arm)


@pytest.fixture(scope="module")
def guards(arm, arm_config):
    """One guard without and one with the QP layer, built once for every example."""
    from modelctl.safety.guard import SafetyGuard

    return {qp: SafetyGuard.from_config(arm, arm_config, qp=qp) for qp in (False, True)}


@pytest.mark.parametrize("qp", [False, True], ids=["hold", "qp"])
@settings(max_examples=120)
@given(data=st.data())
def test_small_commands_never_leave_unsafe(qp, data, arm, arm_config, spheres, independent, guards,
                                           geometry):
    guard = guards[qp]
    q_prev = _start(arm, guard, independent, spheres, data)
    step = np.array(data.draw(st.tuples(*[st.floats(-0.05, 0.05)] * arm.nv)))
    out, verdict = guard.filter(q_prev, q_prev + step, DT)
    _assert_safe(out, q_prev, arm, arm_config, spheres, independent, geometry)
    if not verdict.ok:
        np.testing.assert_array_equal(out, q_prev)


@pytest.mark.parametrize("qp", [False, True], ids=["hold", "qp"])
@settings(max_examples=80)
@given(data=st.data())
def test_any_command_never_leaves_unsafe(qp, data, arm, arm_config, spheres, independent, guards,
                                         geometry):
    guard = guards[qp]
    q_prev = _start(arm, guard, independent, spheres, data)
    command = data.draw(st.one_of(
        st.lists(wild, min_size=arm.nv, max_size=arm.nv),
        st.lists(finite, min_size=0, max_size=8),
        st.just("not a configuration")))
    out, verdict = guard.filter(q_prev, command, DT)
    _assert_safe(out, q_prev, arm, arm_config, spheres, independent, geometry)
    arr = np.asarray(command, dtype=object)
    if arr.shape != (arm.nv,) or not all(
            isinstance(v, float) and np.isfinite(v) for v in arr.tolist()):
        assert verdict.status.value == "held_bad_input"
        np.testing.assert_array_equal(out, q_prev)


@settings(max_examples=60)
@given(data=st.data())
def test_a_sequence_of_commands_stays_safe(data, arm, arm_config, spheres, independent,
                                           geometry, guards):
    """Many cycles, each from the last output: the guard never drifts into unsafety."""
    guard = guards[True]
    q = _start(arm, guard, independent, spheres, data)
    direction = np.array(data.draw(st.tuples(*[st.floats(-1, 1)] * arm.nv)))
    for _ in range(30):
        out, _ = guard.filter(q, q + 0.02 * direction, DT)
        _assert_safe(out, q, arm, arm_config, spheres, independent, geometry)
        q = out.copy()
