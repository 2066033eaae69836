"""The thesis's misprints, reproduced literally and shown wrong (docs/thesis-errata.md).

Each test implements the formula *as printed*, shows that it disagrees with an independent
reference (the DH product of Table 4.1, the link-vector sum of the Omni, numpy's matrix
inverse), and that the corrected formula in modelctl agrees. The sample is fixed, so the
figures quoted in the errata document are reproducible: ``pytest -q -s`` prints them.
"""

from __future__ import annotations

import numpy as np

from modelctl.kinematics import omni, schunk

RNG_SEED = 2012
N = 1000
P = schunk.THESIS
G = omni.THESIS


def _arm_samples() -> np.ndarray:
    rng = np.random.default_rng(RNG_SEED)
    lo = np.array([-np.pi, -1.97, -1.97, -1.97, -np.pi])
    return rng.uniform(lo, -lo, size=(N, 5))


def _omni_samples() -> np.ndarray:
    rng = np.random.default_rng(RNG_SEED)
    t = rng.uniform([-0.96, 0.0, -0.785], [0.96, 1.745, 1.222], size=(N, 3))
    t[:, 2] += t[:, 1]  # absolute theta3 = theta2 + relative elbow
    return t


def printed_4_6_rotation(q: np.ndarray) -> np.ndarray:
    c1, s1 = np.cos(q[:, 0]), np.sin(q[:, 0])
    q234 = q[:, 1] + q[:, 2] + q[:, 3]
    c234, s234 = np.cos(q234), np.sin(q234)
    c5, s5 = np.cos(q[:, 4]), np.sin(q[:, 4])
    return np.stack([
        np.stack([c1 * c234 * c5 - s1 * s5, -c1 * c234 * s5 - s1 * s5, c1 * s234], -1),
        np.stack([s1 * c234 * c5 + c1 * c5, -s1 * c234 * s5 + c1 * s5, s1 * s234], -1),
        np.stack([-s234 * c5, s234 * s5, c234], -1)], -2)


def test_4_6_rotation_entries_t12_t21_t22_are_misprinted():
    q = _arm_samples()
    reference = schunk.dh_chain(q)[:, :3, :3]
    printed = printed_4_6_rotation(q)
    err_printed = np.abs(printed - reference).max(axis=0)
    err_fixed = np.abs(schunk.fk(q)[:, :3, :3] - reference).max()
    print(f"\n(4.6) printed rotation, max error per entry:\n{np.round(err_printed, 3)}"
          f"\n(4.6) corrected: {err_fixed:.1e}")
    wrong = err_printed > 0.5
    assert wrong.tolist() == [[False, True, False], [True, True, False], [False, False, False]]
    assert err_fixed < 1e-12
    # the printed matrix is not even a rotation
    RtR = np.einsum("nji,njk->nik", printed, printed)
    assert np.abs(RtR - np.eye(3)).max() > 0.5


def _ik_with_sign(p: np.ndarray, approach: np.ndarray, vertical_sign: float) -> np.ndarray:
    """Eq. 4.7-4.16 with s1 = vertical_sign * (z - d1); the thesis prints +1."""
    t1, r1 = np.arctan2(p[:, 1], p[:, 0]), np.hypot(p[:, 0], p[:, 1])
    s1 = vertical_sign * (p[:, 2] - P.d1)
    r2, s2 = r1 - P.a4 * np.cos(approach), s1 - P.a4 * np.sin(approach)
    D = (P.a2**2 + P.a3**2 - r2**2 - s2**2) / (2 * P.a2 * P.a3)
    ok = np.abs(D) <= 1
    beta = np.arctan2(np.sqrt(np.clip(1 - D**2, 0, None)), D)
    t3 = np.pi - beta
    alpha = np.arctan2(P.a3 * np.sin(t3), P.a2 + P.a3 * np.cos(t3))
    t2 = np.arctan2(s2, r2) - alpha
    t4 = approach - (t2 + t3)
    q = np.stack([t1, t2, t3, t4, np.zeros_like(t1)], -1)
    q[~ok] = np.nan
    return q


def test_4_8_vertical_offset_has_the_wrong_sign():
    q = _arm_samples()
    horizontal = (P.a2 * np.cos(q[:, 1]) + P.a3 * np.cos(q[:, 1] + q[:, 2])
                  + P.a4 * np.cos(q[:, 1] + q[:, 2] + q[:, 3]))
    q = q[horizontal > 0]                       # the front-reach case the thesis treats
    p, approach = schunk.position(q), q[:, 1] + q[:, 2] + q[:, 3]
    printed = _ik_with_sign(p, approach, +1.0)
    fixed = _ik_with_sign(p, approach, -1.0)
    reach_printed = np.isfinite(printed[:, 0])
    err_printed = np.linalg.norm(schunk.position(printed[reach_printed]) - p[reach_printed], axis=1)
    err_fixed = np.linalg.norm(schunk.position(fixed) - p, axis=1)
    print(f"\n(4.8) printed s1 = z - d1: {np.count_nonzero(~reach_printed)} of {len(q)} "
          f"reachable targets declared unreachable, median position error of the rest "
          f"{np.median(err_printed):.3f} m; corrected s1 = d1 - z: max {err_fixed.max():.1e} m")
    assert np.median(err_printed) > 0.05
    assert err_fixed.max() < 1e-12


def test_4_13_elbow_up_is_the_positive_solution():
    """Table 4.1 pitches positive angles downward, so theta3 > 0 lifts the elbow."""
    q = np.array([0.0, -0.3, 0.9, 0.0, 0.0])               # theta3 > 0, reaching in front
    elbow = np.array([P.a2 * np.cos(q[1]), 0.0, P.d1 - P.a2 * np.sin(q[1])])
    wrist = schunk.position(q) - P.a4 * schunk.approach_vector(q)
    shoulder = np.array([0.0, 0.0, P.d1])
    t = np.dot(elbow - shoulder, wrist - shoulder) / np.dot(wrist - shoulder, wrist - shoulder)
    assert elbow[2] > (shoulder + t * (wrist - shoulder))[2]   # above the line: elbow up


def test_3_11_has_the_wrong_sign_of_pi_over_2():
    theta = _omni_samples()
    p = omni.fk(theta)
    fixed, ok = omni.ik_batch(p)
    printed = fixed.copy()
    printed[:, 2] += np.pi          # theta2 + alpha + pi/2 instead of theta2 + alpha - pi/2
    err_printed = np.linalg.norm(omni.fk(printed) - p, axis=1)
    err_fixed = np.linalg.norm(omni.fk(fixed) - p, axis=1)
    print(f"\n(3.11) printed: min position error {err_printed.min():.3f} m; "
          f"corrected: max {err_fixed.max():.1e} m")
    assert ok.all()
    assert err_printed.min() > 0.05 and err_fixed.max() < 1e-12


def printed_3_16(theta: np.ndarray) -> np.ndarray:
    """(3.16) as printed, reading "c2 - 3" as cos(theta2 - theta3)."""
    c1, s1 = np.cos(theta[:, 0]), np.sin(theta[:, 0])
    c2, s2 = np.cos(theta[:, 1]), np.sin(theta[:, 1])
    c3, s3 = np.cos(theta[:, 2]), np.sin(theta[:, 2])
    rho = G.L1 * c2 + G.L2 * s3
    c23 = np.cos(theta[:, 1] - theta[:, 2])
    del s2  # the printed matrix never uses sin(theta2)
    return np.stack([
        np.stack([-c1 / rho, np.zeros_like(c1), -s1 / rho], -1),
        np.stack([s1 * s3 / (G.L1 * c23), c3 / (G.L1 * c23), c1 * s3 / (G.L1 * c23)], -1),
        np.stack([-c2 * s1 / (G.L2 * c23), c2 / (G.L1 * c23), c1 * c2 / (G.L2 * c23)], -1)], -2)


def test_3_16_entries_g23_and_g32_are_misprinted():
    theta = _omni_samples()
    reference = np.linalg.inv(omni.jacobian(theta))
    printed = printed_3_16(theta)
    scale = np.abs(reference).max(axis=(1, 2), keepdims=True)
    err_printed = (np.abs(printed - reference) / scale).max(axis=0)
    err_fixed = np.abs(omni.jacobian(theta) @ omni.jacobian_inverse(theta) - np.eye(3)).max()
    print(f"\n(3.16) printed, max relative error per entry:\n{np.round(err_printed, 3)}"
          f"\n(3.16) corrected: max |J G - I| = {err_fixed:.1e}")
    assert (err_printed > 0.05).tolist() == [[False, False, False], [False, False, True],
                                             [False, True, False]]
    assert err_fixed < 1e-12
