"""Shared test set-up: hypothesis profile and the shipped models (built once)."""

from __future__ import annotations

from pathlib import Path

import pytest
from hypothesis import HealthCheck, settings

from modelctl.model import RobotModel

settings.register_profile("modelctl", deadline=None, max_examples=150,
                          suppress_health_check=[HealthCheck.too_slow])
settings.load_profile("modelctl")

ROOT = Path(__file__).resolve().parents[1]
URDF_DIR = ROOT / "urdf"


@pytest.fixture(scope="session")
def arm() -> RobotModel:
    return RobotModel.from_urdf(URDF_DIR / "schunk_5dof.urdf")


@pytest.fixture(scope="session")
def omni_model() -> RobotModel:
    return RobotModel.from_urdf(URDF_DIR / "phantom_omni.urdf")


@pytest.fixture(scope="session")
def urdf_dir() -> Path:
    return URDF_DIR
