"""The Schunk closed forms against independent derivations (thesis §4)."""

from __future__ import annotations

import numpy as np
import pytest
from hypothesis import given
from hypothesis import strategies as st

from modelctl.errors import InputError, SingularConfiguration, Unreachable
from modelctl.kinematics import schunk

P = schunk.THESIS
angle = st.floats(-np.pi, np.pi, allow_nan=False)
pitch = st.floats(-1.97, 1.97, allow_nan=False)
configs = st.tuples(angle, pitch, pitch, pitch, angle).map(np.array)


def rz(t: float) -> np.ndarray:
    c, s = np.cos(t), np.sin(t)
    return np.array([[c, -s, 0, 0], [s, c, 0, 0], [0, 0, 1, 0], [0, 0, 0, 1.0]])


def rx(t: float) -> np.ndarray:
    c, s = np.cos(t), np.sin(t)
    return np.array([[1, 0, 0, 0], [0, c, -s, 0], [0, s, c, 0], [0, 0, 0, 1.0]])


def trans(x: float = 0.0, z: float = 0.0) -> np.ndarray:
    T = np.eye(4)
    T[0, 3], T[2, 3] = x, z
    return T


def dh_reference(q: np.ndarray) -> np.ndarray:
    """A1..A5 of Table 4.1 built from elementary motions, independent of the module."""
    rows = [(0.0, -np.pi / 2, P.d1), (P.a2, 0.0, 0.0), (P.a3, 0.0, 0.0),
            (P.a4, np.pi / 2, 0.0), (0.0, 0.0, 0.0)]
    T = np.eye(4)
    for qi, (a, alpha, d) in zip(q, rows, strict=True):
        T = T @ rz(qi) @ trans(z=d) @ trans(x=a) @ rx(alpha)
    return T


@given(configs)
def test_closed_form_fk_equals_dh_product(q):
    """Eq. 4.6 (corrected) equals the product A1 A2 A3 A4 A5 of Table 4.1."""
    np.testing.assert_allclose(schunk.fk(q), dh_reference(q), atol=1e-12)
    np.testing.assert_allclose(schunk.dh_chain(q), dh_reference(q), atol=1e-12)


@given(configs)
def test_roll_wrist_is_a_roll_about_the_approach_axis(q):
    q0 = q.copy()
    q0[4] = 0.0
    base = schunk.fk(q0)
    np.testing.assert_allclose(schunk.fk(q, wrist="roll"), base @ rx(q[4]), atol=1e-12)
    np.testing.assert_allclose(schunk.fk(q, wrist="dh"), base @ rz(q[4]), atol=1e-12)
    np.testing.assert_allclose(schunk.fk(q, wrist="roll")[:3, 3], schunk.fk(q)[:3, 3], atol=1e-15)
    np.testing.assert_allclose(schunk.approach_vector(q), schunk.fk(q, wrist="roll")[:3, 0],
                               atol=1e-15)


@given(configs)
def test_rotation_is_orthonormal(q):
    R = schunk.fk(q)[:3, :3]
    np.testing.assert_allclose(R @ R.T, np.eye(3), atol=1e-12)
    assert np.linalg.det(R) == pytest.approx(1.0, abs=1e-12)


@given(configs)
def test_cutter_tip_is_82mm_along_the_approach(q):
    d = schunk.cutter_tip(q) - schunk.position(q)
    assert np.linalg.norm(d) == pytest.approx(0.082, abs=1e-12)
    np.testing.assert_allclose(d / 0.082, schunk.fk(q, wrist="roll")[:3, 0], atol=1e-12)


@given(configs)
def test_jacobian_matches_finite_differences(q):
    """Eq. 4.19 against central differences of the FK position."""
    h = 1e-6
    J = schunk.jacobian(q)
    for k in range(4):
        dq = np.zeros(5)
        dq[k] = h
        fd = (schunk.position(q + dq) - schunk.position(q - dq)) / (2 * h)
        np.testing.assert_allclose(J[:, k], fd, atol=1e-8)
    dq = np.zeros(5)
    dq[4] = h
    np.testing.assert_allclose(schunk.position(q + dq), schunk.position(q), atol=1e-15)


def test_vectorised_calls_equal_single_calls():
    rng = np.random.default_rng(3)
    Q = rng.uniform(-1.9, 1.9, size=(50, 5))
    np.testing.assert_allclose(schunk.fk(Q), np.stack([schunk.fk(q) for q in Q]), atol=0)
    np.testing.assert_allclose(schunk.jacobian(Q), np.stack([schunk.jacobian(q) for q in Q]),
                               atol=0)


@given(configs)
def test_pinv_is_the_moore_penrose_inverse(q):
    J = schunk.jacobian(q)
    sigma = np.linalg.svd(J, compute_uv=False)
    if sigma[-1] < 1e-4:
        with pytest.raises(SingularConfiguration):
            schunk.pinv(J, tol=1e-7)
        return
    Jp = schunk.pinv(J)
    # J^T (J J^T)^-1 loses about cond(J)^2 eps of accuracy near a singularity
    err = 1e-9 + 100 * (sigma[0] / sigma[-1]) ** 2 * np.finfo(float).eps
    np.testing.assert_allclose(J @ Jp, np.eye(3), atol=err)
    np.testing.assert_allclose(Jp, np.linalg.pinv(J), atol=10 * err / sigma[-1])


def test_pinv_raises_at_the_stretched_singularity():
    J = schunk.jacobian(np.array([0.3, 0.0, 0.0, 0.0, 0.0]))  # arm straight out: rank 2
    with pytest.raises(SingularConfiguration):
        schunk.pinv(J)
    with pytest.raises(InputError):
        schunk.pinv(np.zeros((3, 3)))


def _horizontal_reach(q: np.ndarray) -> float:
    return float(P.a2 * np.cos(q[1]) + P.a3 * np.cos(q[1] + q[2])
                 + P.a4 * np.cos(q[1] + q[2] + q[3]))


@given(configs, st.sampled_from(["up", "down"]))
def test_ik_round_trip(q, elbow):
    """IK∘FK reproduces the position and the approach angle, on both elbows."""
    p = schunk.position(q)
    approach = q[1] + q[2] + q[3]
    reach = "front" if _horizontal_reach(q) >= 0 else "back"
    qi = schunk.ik(p, approach, elbow=elbow, reach=reach, q5=q[4])
    np.testing.assert_allclose(schunk.position(qi), p, atol=1e-12)
    assert abs(schunk.wrap(qi[1] + qi[2] + qi[3] - approach)) < 1e-12
    assert qi[4] == q[4]
    if (elbow == "up") == (q[2] > 0) and abs(q[2]) > 1e-3:
        np.testing.assert_allclose(schunk.wrap(qi[:4] - q[:4]), 0.0, atol=1e-7)


@given(st.floats(-np.pi, np.pi), st.floats(0.05, 1.9), st.floats(-1.9, 1.9))
def test_elbow_up_puts_the_elbow_above_the_shoulder_wrist_line(q1, q3, approach_offset):
    """Geometric meaning of elbow='up' (erratum to the text after eq. 4.13)."""
    q = np.array([q1, -0.4, q3, 0.0, 0.0])
    q[3] = approach_offset - q[1] - q[2]
    p, approach = schunk.position(q), approach_offset
    for elbow, sign in (("up", 1.0), ("down", -1.0)):
        qi = schunk.ik(p, approach, elbow=elbow)
        if _horizontal_reach(qi) < 0:
            continue
        shoulder = np.array([0.0, 0.0, P.d1])
        c1, s1 = np.cos(qi[0]), np.sin(qi[0])
        elbow_pt = shoulder + P.a2 * np.array([c1 * np.cos(qi[1]), s1 * np.cos(qi[1]),
                                               -np.sin(qi[1])])
        wrist = p - P.a4 * schunk.approach_vector(qi)
        t = np.dot(elbow_pt - shoulder, wrist - shoulder) / np.dot(wrist - shoulder,
                                                                   wrist - shoulder)
        height = elbow_pt[2] - (shoulder + t * (wrist - shoulder))[2]
        assert sign * height > 0
        assert sign * qi[2] > 0


def test_ik_out_of_reach_raises_unreachable():
    with pytest.raises(Unreachable, match="out of reach"):
        schunk.ik([2.0, 0.0, 0.3], 0.0)
    assert issubclass(Unreachable, ValueError)


@pytest.mark.parametrize("bad", [[0.1, 0.2], [np.nan, 0, 0], [np.inf, 0, 0]])
def test_ik_rejects_bad_positions(bad):
    with pytest.raises(InputError):
        schunk.ik(bad, 0.0)


def test_ik_rejects_bad_options():
    with pytest.raises(InputError):
        schunk.ik([0.4, 0, 0.1], np.nan)
    with pytest.raises(InputError):
        schunk.ik([0.4, 0, 0.1], 0.0, elbow="sideways")  # type: ignore[arg-type]
    with pytest.raises(InputError):
        schunk.fk(np.zeros(4))
