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


@pytest.fixture(scope="session", autouse=True)
def _proof_cache(tmp_path_factory: pytest.TempPathFactory):
    """The verification cache (:mod:`modelctl.safety.proof_cache`) of the tests' own: a
    test run never reads nor fills the user's ``~/.cache/modelctl`` (child processes
    inherit it)."""
    mp = pytest.MonkeyPatch()
    mp.setenv("MODELCTL_CACHE_DIR", str(tmp_path_factory.mktemp("proof-cache")))
    yield
    mp.undo()


@pytest.fixture(scope="session")
def arm() -> RobotModel:
    return RobotModel.from_urdf(URDF_DIR / "schunk_5dof.urdf")


@pytest.fixture(scope="session")
def omni_model() -> RobotModel:
    return RobotModel.from_urdf(URDF_DIR / "phantom_omni.urdf")


@pytest.fixture(scope="session")
def urdf_dir() -> Path:
    return URDF_DIR


#: test folders and files that run on the real clock (sessions on it, the simulated arm's
#: own thread or process, servo threads, timeouts of child processes): under ``pytest -n 2``
#: (``make test``) they all run one after the other on one worker, so that no two of them
#: compete for the machine and each has a core beside the other worker's ordinary tests
REAL_CLOCK = ("hardware/powercube/", "hardware/loopcan/", "hardware/masters/test_omni.py",
              "hardware/masters/test_omni_session.py",
              "modelctl/net/", "modelctl/loop/", "modelctl/monitor/test_process.py",
              "modelctl/monitor/test_monitor.py", "modelctl/cli/test_monitor.py",
              "modelctl/cli/test_view.py", "modelctl/view/", "modelctl/experiment/test_resume.py",
              "modelctl/experiment/test_runner.py", "modelctl/cli/test_arm.py")


def pytest_collection_modifyitems(config: pytest.Config, items: list[pytest.Item]) -> None:
    for item in items:
        rel = Path(str(item.fspath)).resolve().relative_to(ROOT / "tests").as_posix()
        if rel.startswith(REAL_CLOCK):
            item.add_marker(pytest.mark.xdist_group("real_clock"))
