"""The Phantom Omni closed forms against independent derivations (thesis §3)."""

from __future__ import annotations

import numpy as np
import pytest
from hypothesis import assume, given
from hypothesis import strategies as st

from modelctl.errors import InputError, SingularConfiguration, Unreachable
from modelctl.kinematics import omni

G = omni.THESIS
# device-facts §4.3: waist ±0.96, shoulder 0..1.745, relative elbow -0.785..1.222 rad
thetas = st.tuples(st.floats(-0.96, 0.96), st.floats(0.0, 1.745),
                   st.floats(-0.785, 1.222)).map(lambda t: np.array([t[0], t[1], t[1] + t[2]]))


def test_fk_at_known_points():
    """theta = 0 and the inkwell pose of device-facts §4.2 (mm figures of the source)."""
    np.testing.assert_allclose(omni.fk([0.0, 0.0, 0.0]) / omni.MM, [0.0, -110.0, -35.0],
                               atol=1e-9)
    inkwell = omni.fk(np.radians([0.0, 15.0, -21.0])) / omni.MM
    np.testing.assert_allclose(inkwell, [0.0, -66.1, -88.0], atol=0.1)
    # one user's measured inkwell position (device-facts [INK]): within 0.6 mm
    assert np.linalg.norm(inkwell - [0.0, -65.51, -88.11]) < 0.6


@given(thetas)
def test_fk_is_the_sum_of_the_link_vectors(theta):
    """P = shoulder + L1 (upper-arm direction) + L2 (lower-arm direction), built by hand."""
    t1, t2, t3 = theta
    out = np.array([-np.sin(t1), 0.0, np.cos(t1)])   # horizontal, away from the waist axis
    up = np.array([0.0, 1.0, 0.0])
    shoulder = np.array([0.0, G.L3, -G.L4])
    upper = np.cos(t2) * out + np.sin(t2) * up
    lower = np.cos(t3 - np.pi / 2) * out + np.sin(t3 - np.pi / 2) * up
    np.testing.assert_allclose(omni.fk(theta), shoulder + G.L1 * upper + G.L2 * lower,
                               atol=1e-15)


@given(thetas)
def test_jacobian_matches_finite_differences(theta):
    h = 1e-6
    J = omni.jacobian(theta)
    for k in range(3):
        d = np.zeros(3)
        d[k] = h
        np.testing.assert_allclose(J[:, k], (omni.fk(theta + d) - omni.fk(theta - d)) / (2 * h),
                                   atol=1e-9)


@given(thetas)
def test_jacobian_inverse_is_the_inverse(theta):
    rho, stretch = omni.singularity_measures(theta)
    assume(abs(rho) > 1e-3 and abs(stretch) > 1e-3)
    G_ = omni.jacobian_inverse(theta)
    J = omni.jacobian(theta)
    np.testing.assert_allclose(J @ G_, np.eye(3), atol=1e-9)
    np.testing.assert_allclose(G_, np.linalg.inv(J), rtol=1e-9, atol=1e-9)
    det = -rho * (G.L1 + G.L2) * G.L1 * G.L2 * stretch   # det J = -rho L1 L2 cos(t2 - t3)
    assert np.linalg.det(J) == pytest.approx(det, rel=1e-9, abs=1e-15)


@pytest.mark.parametrize("theta", [
    [0.2, 0.3, 0.3 + np.pi / 2],               # fully stretched: cos(t2 - t3) = 0
    [0.2, np.pi / 2, 0.0],                     # gimbal centre on the waist axis: rho = 0
])
def test_jacobian_inverse_raises_at_singularities(theta):
    with pytest.raises(SingularConfiguration):
        omni.jacobian_inverse(theta)


@given(thetas)
def test_ik_round_trip(theta):
    p = omni.fk(theta)
    back = omni.ik(p)
    np.testing.assert_allclose(omni.fk(back), p, atol=1e-12)
    if omni.singularity_measures(theta)[0] > 1e-4:   # theta1 is undefined on the waist axis
        np.testing.assert_allclose(back, theta, atol=1e-9)


def test_ik_out_of_reach():
    with pytest.raises(Unreachable):
        omni.ik([0.0, 0.025, 0.2])             # 0.37 m from the shoulder > L1 + L2
    with pytest.raises(InputError):
        omni.ik([0.0, np.nan, 0.0])


@given(thetas)
def test_model_q_round_trip(theta):
    q = omni.to_model_q(theta)
    assert q[2] == pytest.approx(theta[2] - theta[1])
    np.testing.assert_allclose(omni.from_model_q(q), theta, atol=1e-15)
