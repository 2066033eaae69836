"""``modelctl arm check-directions`` on the simulated arm (simulated time): a reversed
module is caught and its sign written; nothing moves unless the guard accepts it. The
observer that answers the questions looks at the simulated link (``link_position``), never
at what the driver reads."""

from __future__ import annotations

import dataclasses
import shutil
import tomllib
from pathlib import Path

import numpy as np
import pytest

from hardware.powercube.arm import ArmConfig
from hardware.powercube.driver import DriverOptions
from hardware.powercube.sim import start_simulated_arm, thesis_arm_specs
from modelctl.cli import main
from modelctl.cli.arm import DirectionCheckError, check_directions, describe_motion
from modelctl.clock import SimClock
from modelctl.config import load_config
from modelctl.model import RobotModel
from modelctl.resources import ARM_URDF, shipped_urdf
from modelctl.safety.guard import SafetyGuard

OPTIONS = DriverOptions(timeout=0.25)


@pytest.fixture(scope="module")
def model_and_guard() -> tuple[RobotModel, SafetyGuard]:
    urdf = shipped_urdf(ARM_URDF)
    model = RobotModel.from_urdf(urdf)
    return model, SafetyGuard.from_config(model, load_config(urdf))


def _session(reversed_joint: int | None, clock: SimClock):
    specs = thesis_arm_specs()
    if reversed_joint is not None:
        specs[reversed_joint - 1] = dataclasses.replace(specs[reversed_joint - 1],
                                                        direction=-1)
    return start_simulated_arm(config=ArmConfig(options=OPTIONS), specs=specs,
                               clock=clock.now)


class Observer:
    """Answers yes to every "move now?" and says whether the link really moved by + the
    step when asked "did it?" (the model's prediction is for +step on that joint)."""

    def __init__(self, sim) -> None:
        self.sim = sim
        self.before = 0.0
        self.prompts: list[str] = []

    def __call__(self, prompt: str) -> bool:
        self.prompts.append(prompt)
        j = int(prompt.split()[1].rstrip(":")) if prompt.startswith("Joint") else 0
        if "move by" in prompt:
            self.before = self.sim.snapshot(j).link_position
            return True
        if "Did it?" in prompt:
            return self.sim.snapshot(j).link_position - self.before > 0.04
        return True


def test_reversed_module_is_caught_and_the_arm_returns(model_and_guard) -> None:
    model, guard = model_and_guard
    clock = SimClock()
    with _session(2, clock) as s:
        obs = Observer(s.sim)
        learned = check_directions(s.arm, model, guard, (1, 1, 1, 1, 1), obs, lambda _: None,
                                   sleep=clock.sleep, speed=0.2)
        assert learned == (1, -1, 1, 1, 1)
        assert any("should move down" in p for p in obs.prompts)
        # every joint is back where it started, in the simulated world
        assert all(abs(s.sim.snapshot(j).link_position) < 1e-4 for j in range(1, 6))
        assert s.sim.forbidden_frames() == []


def test_guard_refusal_moves_nothing(model_and_guard) -> None:
    model, guard = model_and_guard
    clock = SimClock()
    with _session(None, clock) as s:
        near = np.array([3.12, 0.0, 0.0, 0.0, 0.0])  # +0.05 would pass the guard's limit
        s.arm.move_joints(near)
        with pytest.raises(DirectionCheckError,
                           match=r"joint 1: the guard refuses the test step \(rejected_limit"
                                 r".*nothing moved"):
            check_directions(s.arm, model, guard, (1, 1, 1, 1, 1), Observer(s.sim),
                             lambda _: None, sleep=clock.sleep, speed=0.2)
        # the first joint's step is refused: nothing left its pose
        for j in range(1, 6):
            assert s.sim.snapshot(j).link_position == pytest.approx(near[j - 1], abs=1e-4)


def test_area_not_clear_stops_before_anything(capsys) -> None:
    code = main(["arm", "check-directions", "--sim", "--answers", "n"])
    assert code == 2
    assert "area is not clear; nothing moved" in capsys.readouterr().err


def test_cli_writes_the_learned_sign_with_the_date(tmp_path: Path, capsys) -> None:
    urdf = Path(shipped_urdf(ARM_URDF))
    shutil.copy(urdf, tmp_path / urdf.name)
    shutil.copy(urdf.with_suffix(".toml"), tmp_path / urdf.with_suffix(".toml").name)
    copy = tmp_path / urdf.name
    answers = "y," + ",".join(["y,y", "y,n", "y,y", "y,y", "y,y"])
    assert main(["arm", "check-directions", "--urdf", str(copy), "--sim", "--sim-reverse", "2",
                 "--speed", "0.3", "--answers", answers]) == 0
    raw = tomllib.loads(copy.with_suffix(".toml").read_text())
    assert raw["arm"]["signs"] == [1, -1, 1, 1, 1]
    assert len(raw["arm"]["directions_checked"]) == 10
    assert "# The PowerCube arm" in copy.with_suffix(".toml").read_text()  # comments kept
    assert "written to" in capsys.readouterr().out


def test_describe_motion() -> None:
    assert describe_motion(np.array([0.0, 0.0, -0.012])) == \
        "the cutter tip should move down by 1.2 cm"
    assert describe_motion(np.array([0.02, 0.001, 0.0])).endswith("forward by 2.0 cm")
