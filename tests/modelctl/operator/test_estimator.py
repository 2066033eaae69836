"""The response model's solves: the kept systems give what building them afresh gives, bit
for bit, and are rebuilt when Θ changes."""

from __future__ import annotations

import warnings

import numpy as np
import pytest

from modelctl.operator.estimator import DampedSystem, ResponseModel


def fresh_stylus_velocity(model: ResponseModel, v, d, horizon, damping) -> np.ndarray:
    A = model.M + model.R * horizon
    b = v - model.R @ d
    AtA = A.T @ A
    scale = max(float(np.trace(AtA)) / 3.0, 1e-9)
    return np.linalg.solve(AtA + np.eye(3) * damping * scale, A.T @ b)


def fresh_mixed(model: ResponseModel, rate, v, damping) -> np.ndarray:
    A = np.where(np.array(rate)[None, :], model.R, model.M)
    AtA = A.T @ A
    scale = max(float(np.trace(AtA)) / 3.0, 1e-9)
    return np.linalg.solve(AtA + np.eye(3) * damping * scale, A.T @ v)


def trained(seed: int) -> ResponseModel:
    rng = np.random.default_rng(seed)
    model = ResponseModel()
    truth = rng.normal(0.0, 0.3, (3, 6))
    for _ in range(20):
        phi = rng.normal(0.0, 0.1, 6)
        model.update(phi, truth @ phi)
    return model


def test_a_damped_system_solves_as_numpy_does_bit_for_bit():
    rng = np.random.default_rng(0)
    for _ in range(200):
        A = rng.normal(0.0, rng.uniform(1e-3, 1.0), size=(3, 3))
        damping = rng.uniform(0.0, 0.1)
        system = DampedSystem(A, damping)
        scale = max(float(np.trace(A.T @ A)) / 3.0, 1e-9)
        for v in rng.normal(size=(5, 3)):
            assert system.solve(v) == \
                np.linalg.solve(A.T @ A + np.eye(3) * damping * scale, A.T @ v).tolist()


def test_a_singular_system_fails_as_numpys_solve_does():
    system = DampedSystem(np.zeros((3, 3)), 0.0)
    with warnings.catch_warnings():
        warnings.simplefilter("error")
        with pytest.raises(np.linalg.LinAlgError, match="Singular"):
            system.solve(np.ones(3))


def test_the_kept_systems_answer_as_fresh_ones_and_follow_the_learning():
    rng = np.random.default_rng(1)
    model = trained(1)
    rate = (True, False, True)
    for step in range(30):
        v, d = rng.normal(0.0, 0.05, 3), rng.normal(0.0, 0.2, 3)
        assert model.stylus_velocity(v, d, 0.5, 0.02) == \
            fresh_stylus_velocity(model, v, d, 0.5, 0.02).tolist()
        assert model.mixed_velocity(rate, v, 0.02) == fresh_mixed(model, rate, v, 0.02).tolist()
        if step % 3 == 0:       # Θ changes between cycles now and then
            phi = rng.normal(0.0, 0.1, 6)
            model.update(phi, rng.normal(0.0, 0.05, 3))
    before = model.stylus_velocity(v, d, 0.5, 0.02)
    model.seed(np.eye(3) * 0.2, np.eye(3) * 0.1)
    after = model.stylus_velocity(v, d, 0.5, 0.02)
    assert after != before and after == fresh_stylus_velocity(model, v, d, 0.5, 0.02).tolist()
