"""The scripted operator on its own: closed loops through simple plants instead of the arm
(a cutter that follows the stylus by a position or a speed law the operator has never
seen), so that its behaviour, its determinism and its cheap paths are checked in well
under a second per run."""

from __future__ import annotations

import math

import numpy as np
import pytest

from hardware.masters.sim_omni import SimOmni
from modelctl.clock import SimClock
from modelctl.operator.scripted import ScriptedOperator
from modelctl.resources import ARM_URDF, shipped_urdf
from modelctl.scene.scene import Scene, scene_path_for
from modelctl.scene.task import TaskState
from modelctl.seams import CUT, DEADMAN

PERIOD = 0.01
#: stylus (θ1, θ2, θ3 − θ2) → cutter, m/rad (position law) or m/s per rad (speed law)
GAIN = np.array([[0.05, -0.50, 0.05], [0.60, 0.0, 0.0], [0.0, 0.10, 0.50]])


@pytest.fixture(scope="module")
def scene() -> Scene:
    return Scene.load(scene_path_for(shipped_urdf(ARM_URDF)), 0.0)


class SetJointsOnly:
    """A hand with only the Hand protocol's setters (no ``set_armature``)."""

    def __init__(self, omni: SimOmni) -> None:
        self._omni = omni
        self.n_joints = omni.n_joints
        self.ranges = omni.ranges

    def set_joints(self, theta):
        return self._omni.set_joints(theta)

    def set_buttons(self, buttons: int) -> None:
        self._omni.set_buttons(buttons)

    def read(self):
        return self._omni.read()

    def close(self) -> None:
        self._omni.close()


def run(scene: Scene, law: str, *, seed: int = 0, seconds: float = 300.0,
        fast_hand: bool = True, realistic: bool = False):
    """Close the loop: the operator's hand drives a cutter by ``law`` (a first-order lag
    of 0.08 s behind the command, as the smoothing would), the cut button cuts where the
    cutter is. Returns the operator, the task and the hand's reading every cycle."""
    clock = SimClock()
    task = TaskState(scene)
    omni = SimOmni(clock, realistic=realistic, seed=seed)
    hand = omni if fast_hand else SetJointsOnly(omni)
    op = ScriptedOperator(hand, clock, task, seed=seed)
    tip = np.array([0.45, 0.0, 0.30])
    cmd = tip.copy()
    engaged_at: tuple[np.ndarray, np.ndarray] | None = None
    cut_was = False
    readings = []
    t = 0.0
    for k in range(1, int(seconds / PERIOD) + 1):
        if op.done:
            break
        t = k * PERIOD
        clock.sleep_until(t)
        ms = op.read()
        readings.append(np.append(ms.joints, ms.buttons))
        j = ms.joints
        s = np.array([j[0], j[1], j[2] - j[1]])
        if ms.buttons & DEADMAN:
            if engaged_at is None:
                engaged_at = (s.copy(), cmd.copy())
            s0, c0 = engaged_at
            if law == "position":
                cmd = c0 + GAIN @ (s - s0)
            else:
                cmd = cmd + PERIOD * 1.5 * (GAIN @ (s - s0))
        else:
            engaged_at = None
        tip = tip + (cmd - tip) * (PERIOD / 0.08)
        cut = bool(ms.buttons & CUT)
        if cut and not cut_was and ms.buttons & DEADMAN:
            task.cut(t, tip)
        cut_was = cut
        op.observe(t, tip)
    return op, task, np.array(readings)


@pytest.mark.parametrize("law", ["position", "speed"])
def test_it_learns_an_unknown_law_and_cuts_the_three_red_wires(scene, law):
    op, task, _ = run(scene, law)
    assert op.done
    assert (task.wires_cut, task.wrong_wires_cut, task.stations_lost) == (3, 0, 0)
    # the familiarisation told the laws apart, axis by axis
    assert op.rate_axes.tolist() == [law == "speed"] * 3
    phases = [p for _, p in op.log]
    assert phases[0] == "probe" and phases[-1] == "done"
    assert phases.count("cut") >= 3


def test_the_same_seed_gives_the_same_hand_cycle_for_cycle(scene):
    _, _, a = run(scene, "position", seed=3, seconds=40.0)
    _, _, b = run(scene, "position", seed=3, seconds=40.0)
    _, _, c = run(scene, "position", seed=4, seconds=40.0)
    assert np.array_equal(a, b)
    assert a.shape == c.shape and not np.array_equal(a, c)     # aim and tremor differ


@pytest.mark.parametrize("realistic", [False, True], ids=["exact", "noisy-omni"])
def test_the_cheap_hand_setter_poses_the_hand_as_set_joints_does(scene, realistic):
    # the speed law: the joystick path of the operator, the position axes held too
    _, _, fast = run(scene, "speed", seconds=30.0, realistic=realistic)
    _, _, generic = run(scene, "speed", seconds=30.0, realistic=realistic, fast_hand=False)
    assert np.array_equal(fast, generic)


def test_its_draws_are_the_stream_of_one_normal_call_per_draw(scene):
    clock = SimClock()
    op = ScriptedOperator(SimOmni(clock), clock, TaskState(scene), seed=11)
    reference = np.random.default_rng(11)
    scales = [0.001, 0.002, 0.0, 0.5] * 100       # past several refills of the block
    for scale in scales:
        assert op._normal3(scale) == tuple(reference.normal(0.0, scale, 3).tolist())
    for scale in (-1.0, -0.0, math.nan, math.inf):      # refused, or not, as numpy does
        try:
            expected = tuple(reference.normal(0.0, scale, 3).tolist())
        except ValueError:
            with pytest.raises(ValueError, match="scale < 0"):
                op._normal3(scale)
        else:
            assert np.array_equal(op._normal3(scale), expected, equal_nan=True)
