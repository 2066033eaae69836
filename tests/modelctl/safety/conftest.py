"""Fixtures of the safety tests: the shipped arm's configuration, sphere model and guards."""

from __future__ import annotations

import pytest

from modelctl.config import load_config
from modelctl.safety.guard import SafetyGuard
from modelctl.safety.spheres import SphereModel


@pytest.fixture(scope="session")
def arm_config(arm):
    return load_config(arm.urdf.path, required=True)


@pytest.fixture(scope="session")
def spheres(arm, arm_config) -> SphereModel:
    return SphereModel.from_settings(arm, arm_config.safety.self_collision, arm_config.path)


@pytest.fixture()
def guard(arm, arm_config) -> SafetyGuard:
    return SafetyGuard.from_config(arm, arm_config, qp=False)


@pytest.fixture()
def qp_guard(arm, arm_config) -> SafetyGuard:
    return SafetyGuard.from_config(arm, arm_config, qp=True)


@pytest.fixture(scope="session")
def independent():
    """The independent checker (tests/modelctl/safety/independent.py) as a module."""
    import importlib.util
    from pathlib import Path

    path = Path(__file__).with_name("independent.py")
    spec = importlib.util.spec_from_file_location("safety_independent", path)
    module = importlib.util.module_from_spec(spec)
    assert spec.loader is not None
    spec.loader.exec_module(module)
    return module
