"""The UR5 and the Panda of example-robot-data (a test dependency) and the shipped arm, each
fitted once per run."""

from __future__ import annotations

import shutil
import site
import sys
from pathlib import Path

import pytest

from modelctl.cli import main
from modelctl.config import load_config
from modelctl.model import RobotModel
from modelctl.safety.spheres import SphereModel

ARMS = {"ur5": "robots/ur_description/urdf/ur5_robot.urdf",
        "panda": "robots/panda_description/urdf/panda.urdf"}
#: small counts keep the tests fast; `modelctl spheres fit` and `verify-spheres` with the
#: defaults are the recorded runs (docs/performance.md, ## Sphere fitting)
FIT_SAMPLES = "300"


def share_dir() -> Path:
    """The folder that holds the package 'example-robot-data' (its cmeel prefix)."""
    for base in (*site.getsitepackages(), *sys.path):
        candidate = Path(base) / "cmeel.prefix" / "share"
        if (candidate / "example-robot-data").is_dir():
            return candidate
    raise AssertionError("example-robot-data is a test dependency: pip install -e '.[test]'")


@pytest.fixture(scope="session")
def share() -> Path:
    return share_dir()


#: the shipped arm, re-fitted from its URDF (``--replace``: its hand-tuned model is not kept)
SHIPPED = "schunk_5dof"


@pytest.fixture(scope="session", params=[*sorted(ARMS), SHIPPED])
def fitted(request, share, urdf_dir, tmp_path_factory
           ) -> tuple[str, Path, RobotModel, SphereModel]:
    """(name, URDF copy, model, sphere model) after `modelctl spheres fit` on a copy."""
    name = request.param
    folder = tmp_path_factory.mktemp(name)
    if name == SHIPPED:
        for f in (f"{SHIPPED}.urdf", f"{SHIPPED}.toml"):
            shutil.copy(urdf_dir / f, folder / f)
        urdf, extra = folder / f"{SHIPPED}.urdf", ["--replace"]
    else:
        urdf, extra = folder / Path(ARMS[name]).name, []
        shutil.copy(share / "example-robot-data" / ARMS[name], urdf)
    code = main(["spheres", "fit", "--urdf", str(urdf), "--package-dir", str(share),
                 "--samples", FIT_SAMPLES, "--json", *extra])
    assert code == 0          # 0: the written model's enclosure is certified
    cfg = load_config(urdf, required=True)
    model = RobotModel.from_urdf(urdf, [share], cfg.model.lock)
    return name, urdf, model, SphereModel.from_settings(model, cfg.safety.self_collision,
                                                        cfg.path)
