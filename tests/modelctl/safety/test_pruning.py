"""The proof that a sphere pair never overlaps: its ball bound and its verdicts, checked by
sampling with Pinocchio's kinematics (not the chain table the proof walks)."""

from __future__ import annotations

import numpy as np
import pinocchio as pin
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from modelctl.kinematics.chain import Chain
from modelctl.model import RobotModel
from modelctl.safety import kernels, pruning
from modelctl.safety.settings import SelfCollisionSettings, SphereSpec
from modelctl.safety.spheres import SphereModel

pytestmark = pytest.mark.filterwarnings("ignore::DeprecationWarning")


def _frame_point(model: RobotModel, data, q: np.ndarray, joint: int, stop: int,
                 local: np.ndarray) -> np.ndarray:
    """Pinocchio: the point ``local`` of joint ``joint``'s frame, in joint ``stop``'s frame."""
    pin.forwardKinematics(model.pin, data, model.to_pinocchio(q, pin.neutral(model.pin)))
    world = data.oMi[joint].act(local)
    return data.oMi[stop].actInv(world)


@settings(max_examples=60, deadline=None)
@given(data=st.data())
def test_ball_encloses_every_position_over_the_box(arm: RobotModel, data):
    table = kernels.pack_chain(Chain.from_model(arm))
    lo0, hi0 = pruning.joint_intervals(arm.lower, arm.upper, table)
    joint = data.draw(st.integers(1, arm.pin.njoints - 1))
    ancestors = [0]
    j = joint
    while j > 0:
        j = int(arm.pin.parents[j])
        ancestors.append(j)
    stop = data.draw(st.sampled_from(sorted(set(ancestors))))
    local = np.array(data.draw(st.lists(st.floats(-0.3, 0.3), min_size=3, max_size=3)))
    u = np.array(data.draw(st.lists(st.floats(0, 1), min_size=2 * arm.nv,
                                    max_size=2 * arm.nv))).reshape(2, -1)
    lo = lo0 + (hi0 - lo0) * u.min(axis=0)
    hi = lo0 + (hi0 - lo0) * u.max(axis=0)
    x = np.empty(3)
    r = pruning._ball(table, joint, stop, local, lo, hi, x, np.zeros(arm.nv))
    assert r >= 0.0
    rng = np.random.default_rng(data.draw(st.integers(0, 2**31)))
    pdata = arm.pin.createData()
    corners = rng.integers(0, 2, size=(32, arm.nv))
    qs = np.vstack([lo + (hi - lo) * rng.random((96, arm.nv)), np.where(corners, hi, lo)])
    for q in qs:
        p = _frame_point(arm, pdata, q, joint, stop, local)
        assert np.linalg.norm(p - x) <= r + 1e-9


def test_proven_pairs_never_overlap_and_overlapping_pairs_are_kept(arm, spheres):
    full = spheres.unpruned()
    assert full.candidate_pairs == len(full.pair_i) > len(spheres.pair_i)
    rng = np.random.default_rng(3)
    q = np.vstack([arm.sample(rng, 20000),
                   np.where(rng.integers(0, 2, (2000, arm.nv)), arm.upper, arm.lower)])
    chain = Chain.from_model(arm)
    R, p = chain.forward(q)
    margins = full.pair_margins(full.world_centres(R, p))       # (N, all candidate pairs)
    kept = {(int(i), int(j)) for i, j in zip(spheres.pair_i, spheres.pair_j, strict=True)}
    is_kept = np.array([(int(i), int(j)) in kept
                        for i, j in zip(full.pair_i, full.pair_j, strict=True)])
    assert (margins[:, ~is_kept] > 0).all()                  # proven far: never overlapping
    overlapping = (margins < 0).any(axis=0)
    assert overlapping.any() and is_kept[overlapping].all()  # what does overlap is checked
    # the same verdicts on every sample, from the compiled batch check of both models
    a, _ = spheres.batch_min(chain, q)
    b, _ = full.batch_min(chain, q)
    assert np.array_equal(a < 0, b < 0)


SPHERE_TWO_LINKS = """<?xml version="1.0"?>
<robot name="two">
  <link name="base"/>
  <link name="a"/>
  <link name="b"/>
  <link name="c"/>
  <joint name="j1" type="revolute"><parent link="base"/><child link="a"/>
    <origin xyz="0 0 0.1"/><axis xyz="0 0 1"/>
    <limit lower="-0.5" upper="0.5" effort="1" velocity="1"/></joint>
  <joint name="j2" type="revolute"><parent link="a"/><child link="b"/>
    <origin xyz="0 0 0.1"/><axis xyz="0 1 0"/>
    <limit lower="-0.5" upper="0.5" effort="1" velocity="1"/></joint>
  <joint name="j3" type="{kind}"><parent link="b"/><child link="c"/>
    <origin xyz="0 0 0.5"/><axis xyz="0 1 0"/>
    <limit lower="{lower}" upper="{upper}" effort="1" velocity="1"/></joint>
</robot>
"""


def _model(tmp_path, kind="revolute", lower="-3.0", upper="3.0") -> RobotModel:
    path = tmp_path / "two.urdf"
    path.write_text(SPHERE_TWO_LINKS.format(kind=kind, lower=lower, upper=upper))
    return RobotModel.from_urdf(path)


def _spheres(model, base_centre) -> SphereModel:
    spec = (SphereSpec(link="base", name="base", radii=(0.05,), centres=(tuple(base_centre),)),
            SphereSpec(link="c", name="tip", radii=(0.05,), centres=((0.0, 0.0, 0.3),)))
    return SphereModel.from_settings(model, SelfCollisionSettings(
        buffer=0.005, clearance=0.0, ignore=(), spheres=spec))


def test_a_pair_out_of_reach_is_pruned_and_one_within_reach_is_kept(tmp_path):
    model = _model(tmp_path)
    # the tip sphere stays within 0.1 + 0.1 + 0.5 + 0.3 = 1.0 m of the base origin
    assert len(_spheres(model, (1.2, 0, 0)).pair_i) == 0   # 1.2 - 1.0 > 0.105: proven
    # j3 sweeps the tip on a 0.3 m circle about (0, 0, 0.7) that passes 6 cm from this one
    near = _spheres(model, (0.3, 0, 0.5))
    assert len(near.pair_i) == 1 and near.candidate_pairs == 1


@pytest.mark.parametrize("kind,lower,upper", [("revolute", "-3.0", "3.0"),
                                              ("prismatic", "-0.2", "0.4")])
@settings(max_examples=25, deadline=None)
@given(centre=st.lists(st.floats(-1.6, 1.6), min_size=3, max_size=3))
def test_every_proven_pair_stays_apart_in_samples(tmp_path_factory, kind, lower, upper,
                                                  centre):
    model = _model(tmp_path_factory.mktemp("m"), kind, lower, upper)
    sm = _spheres(model, centre)
    if len(sm.pair_i):
        return                                   # kept: nothing is claimed
    rng = np.random.default_rng(0)
    corners = np.where(rng.integers(0, 2, (64, model.nv)), model.upper, model.lower)
    data = model.pin.createData()
    for q in np.vstack([model.sample(rng, 400), corners]):
        tip = _frame_point(model, data, q, 3, 0, np.array([0.0, 0.0, 0.3]))
        assert np.linalg.norm(tip - np.array(centre)) > 0.105
