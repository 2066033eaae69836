"""The joint map at the Arm seam (issue 13), on a simulated arm whose module 2 is mounted
reversed or with its zero elsewhere (``ModuleSpec.direction`` / ``zero_offset``). The truth
is the simulated link angle (``ModuleSnapshot.link_position``), never the driver's reading."""

from __future__ import annotations

import dataclasses

import numpy as np
import pytest

from hardware.jointmap import JointMap
from hardware.powercube.arm import ArmConfig
from hardware.powercube.errors import CommandError
from hardware.powercube.sim import start_simulated_arm, thesis_arm_specs

from .conftest import TEST_OPTIONS

#: model limits, asymmetric on joint 2 (as a URDF may be) so that a wrong sign shows
LOWER = np.array([-3.1, -0.5, -1.9, -1.9, -3.1])
UPPER = np.array([3.1, 1.9, 1.9, 1.9, 3.1])
VEL = np.array([0.42, 0.42, 0.44, 0.44, 0.44])


def specs_with_joint2(direction: int, zero_offset: float = 0.0) -> list:
    specs = thesis_arm_specs()
    # module 2's own limits, in its coordinates, cover the model's [-0.5, 1.9] through the
    # true mount: module = direction · (q − zero_offset)
    lo, hi = sorted((direction * (-0.52 - zero_offset), direction * (1.92 - zero_offset)))
    specs[1] = dataclasses.replace(specs[1], direction=direction, zero_offset=zero_offset,
                                   min_pos=lo, max_pos=hi)
    return specs


def config(jmap: JointMap | None) -> ArmConfig:
    return ArmConfig.from_model_limits(LOWER, UPPER, VEL, options=TEST_OPTIONS,
                                       joint_map=jmap)


def test_reversed_joint_with_the_identity_map_stops_start_up() -> None:
    with pytest.raises(CommandError, match=r"joint 2 \(module 2\): the model allows "
                       r"\[-0\.5000, 1\.9000\] but the module's own limits.*\[-1\.9200, "
                       r"0\.5200\].*check-directions"):
        start_simulated_arm(config=config(None), specs=specs_with_joint2(-1))


def test_velocity_the_module_cannot_do_stops_start_up() -> None:
    fast = ArmConfig.from_model_limits(LOWER, UPPER, VEL * 2, options=TEST_OPTIONS)
    with pytest.raises(CommandError, match=r"joint 1 \(module 1\): the model allows 0.84"):
        start_simulated_arm(config=fast, specs=specs_with_joint2(1))


@pytest.mark.parametrize(("direction", "offset"), [(-1, 0.0), (1, 0.3), (-1, -0.2)])
def test_right_map_follows_model_commands(direction: int, offset: float) -> None:
    jmap = JointMap([1, direction, 1, 1, 1], [0.0, offset, 0.0, 0.0, 0.0])
    with start_simulated_arm(config=config(jmap), specs=specs_with_joint2(direction, offset)
                             ) as s:
        arm, sim = s.arm, s.sim
        q = arm.read().q
        assert q[1] == pytest.approx(offset, abs=1e-6)  # the module's zero, in the model
        target = q.copy()
        for _ in range(60):  # +0.12 rad on joint 2 at 0.2 rad/s, in model coordinates
            target[1] += 0.002
            state = arm.send(target, 0.01)
            sim.wait_for(lambda x: False, timeout=0.005)
        for _ in range(10):
            state = arm.send(target, 0.01)
            sim.wait_for(lambda x: False, timeout=0.005)
        assert sim.wait_for(lambda x: abs(x.snapshot(2).link_position - target[1]) < 1e-4,
                            timeout=2.0)
        assert arm.read().q[1] == pytest.approx(target[1], abs=1e-4)
        assert state.q.shape == (5,)
        arm.move_joints(np.array([0.0, offset + 0.05, 0.0, 0.0, 0.0]))
        assert sim.snapshot(2).link_position == pytest.approx(offset + 0.05, abs=1e-5)
