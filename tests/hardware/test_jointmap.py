"""``JointMap``: module = sign · (q − offset), checked against the formula written out per
joint (independent of the vectorised code), for rotary (rad) and linear (m) joints."""

from __future__ import annotations

import math

import numpy as np
import pytest
from hypothesis import given
from hypothesis import strategies as st

from hardware.jointmap import JointMap

_rotary = st.tuples(st.sampled_from([1, -1]), st.floats(-math.pi, math.pi),
                    st.floats(-3.2, 3.2))
_linear = st.tuples(st.sampled_from([1, -1]), st.floats(-0.05, 0.05), st.floats(0.0, 0.07))


@given(st.lists(st.one_of(_rotary, _linear), min_size=1, max_size=8))
def test_round_trip_and_formula(joints: list[tuple[int, float, float]]) -> None:
    signs = [s for s, _, _ in joints]
    offsets = [o for _, o, _ in joints]
    q = np.array([v for _, _, v in joints])
    jm = JointMap(signs, offsets)
    m = jm.to_module(q)
    for i, (s, o, v) in enumerate(joints):
        assert m[i] == pytest.approx(s * (v - o), abs=1e-12)
        assert jm.joint_to_module(i, v) == pytest.approx(m[i], abs=1e-12)
    back = jm.to_model(m)
    np.testing.assert_allclose(back, q, atol=1e-12)
    out = np.empty(len(q))
    assert jm.to_module(q, out=out) is out  # in place, no allocation


@given(st.sampled_from([1, -1]), st.floats(-1.0, 1.0), st.floats(-2.0, 0.0),
       st.floats(0.0, 2.0))
def test_ranges_are_ordered_and_map_their_ends(sign: int, offset: float, lo: float,
                                               hi: float) -> None:
    jm = JointMap([sign], [offset])
    a, b = jm.range_to_module(0, lo, hi)
    assert a <= b
    assert {round(a, 9), round(b, 9)} == {round(sign * (lo - offset), 9),
                                          round(sign * (hi - offset), 9)}
    c, d = jm.range_to_model(0, a, b)
    assert c == pytest.approx(lo, abs=1e-9) and d == pytest.approx(hi, abs=1e-9)


def test_identity_and_validation() -> None:
    assert JointMap.identity(3).is_identity
    assert not JointMap([1, -1]).is_identity
    assert JointMap([1, 1]).with_sign(1, -1) == JointMap([1, -1])
    with pytest.raises(ValueError, match="sign 2 must be"):
        JointMap([1, 2])
    with pytest.raises(ValueError, match="offset nan"):
        JointMap([1], [math.nan])
    with pytest.raises(ValueError, match="one per joint"):
        JointMap([1, 1], [0.0])
