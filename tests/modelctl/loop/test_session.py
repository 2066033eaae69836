"""End to end on the simulated arm: the scripted operator cuts the three red wires through
every part of Figure 5.1 (master → strategy → smoothing → guard → PowerCube bus → arm), and
the independent bus monitor, judging each commanded configuration with the exact geometry,
counts no unsafe command. Each session takes 70-100 s of simulated time, 20-40 s of wall.
"""

from __future__ import annotations

import csv
import dataclasses
import json
import textwrap

import pytest

from hardware.jointmap import JointMap
from hardware.powercube.sim import thesis_arm_specs
from modelctl.loop.session import SessionOptions, build_session


def run(**kw):
    with build_session(SessionOptions(**kw)) as s:
        return s.run(), s


def reversed_joint_2() -> dict:
    """Module 2 mounted the other way round (issue 13) and the map that says so."""
    specs = thesis_arm_specs()
    specs[1] = dataclasses.replace(specs[1], direction=-1)
    return {"sim_specs": specs, "joint_map": JointMap([1, -1, 1, 1, 1])}


# bpsc runs on an arm whose module 2 turns the other way (with the right joint map): the
# guard, the strategy and the log see model joint values; only the Arm seam and the bus
# monitor know the modules' (issue 13)
@pytest.mark.parametrize(("strategy", "arm"), [("ppc", {}), ("bpsc", reversed_joint_2())],
                         ids=["ppc", "bpsc-reversed-joint-2"])
def test_the_scripted_operator_cuts_the_three_wires(strategy, arm, tmp_path):
    summary, session = run(strategy=strategy, duration=400.0, run_dir=tmp_path, **arm)
    assert summary["halt"] is None, summary["halt"]
    assert summary["end"] == "task_finished"
    assert (summary["wires_cut"], summary["wrong_wires_cut"], summary["stations_lost"]) == \
        (3, 0, 0)
    assert summary["unsafe_commands"] == 0
    assert summary["commands_judged_by_monitor"] >= summary["cycles"]
    assert summary["min_table_clearance_m"] > 0 and summary["min_self_distance_m"] > 0
    # the run folder: the per-cycle log (one row per cycle), the events, the summary
    folder = session.run_dir
    rows = list(csv.DictReader((folder / "cycles.csv").open()))
    assert len(rows) == summary["cycles"]
    assert {r["status"] for r in rows} <= {"accepted", "projected", "released",
                                          "rejected_rule", "rejected_table",
                                          "rejected_self_collision", "rejected_limit",
                                          "rejected_velocity"}
    events = json.loads((folder / "events.json").read_text())
    cuts = [e for e in events if e["event"] == "cut"]
    assert [c["outcome"] for c in cuts].count("red") == 3
    written = json.loads((folder / "summary.json").read_text())
    assert written["wires_cut"] == 3
    # the run folder says what ran
    setup = written["setup"]
    assert setup["strategy"] == strategy and setup["seed"] == 0 and setup["qp"] is False
    assert setup["urdf"].endswith("schunk_5dof.urdf")
    assert setup["scene"].endswith("schunk_5dof.scene.toml")
    assert not (folder / "cycles.bin").exists()


PLUGIN = '''
import numpy as np
from strategies.ppc import PositionPosition

class Mirrored(PositionPosition):
    """A strategy the scripted operator has never seen: PPC with the waist mirrored
    (stylus left -> cutter right) and other gains."""
    name = "mirrored"

def make(model, params, where):
    return Mirrored(model, np.array([-1.2, -0.8, 0.0, -1.2, 1.0]))
'''


def test_a_strategy_the_operator_has_never_seen(tmp_path, monkeypatch):
    info = tmp_path / "mirrorplug-1.0.dist-info"
    info.mkdir()
    (info / "METADATA").write_text("Metadata-Version: 2.1\nName: mirrorplug\nVersion: 1.0\n")
    (info / "entry_points.txt").write_text(
        "[modelctl.strategies]\nmirrored = mirrorplug_strategy:make\n")
    (tmp_path / "mirrorplug_strategy.py").write_text(textwrap.dedent(PLUGIN))
    monkeypatch.syspath_prepend(str(tmp_path))
    summary, _ = run(strategy="mirrored", duration=400.0, run_dir=None)
    assert summary["halt"] is None
    assert summary["wires_cut"] == 3 and summary["wrong_wires_cut"] == 0
    assert summary["unsafe_commands"] == 0


def test_the_same_seed_gives_the_same_session_cycle_for_cycle(tmp_path):
    a, sa = run(duration=6.0, run_dir=tmp_path / "a", seed=4)
    b, sb = run(duration=6.0, run_dir=tmp_path / "b", seed=4)
    ca = (sa.run_dir / "cycles.csv").read_text().splitlines()
    cb = (sb.run_dir / "cycles.csv").read_text().splitlines()
    # compute_us (the last column) is wall time; everything else must agree exactly
    strip = [line.rsplit(",", 1)[0] for line in ca]
    assert strip == [line.rsplit(",", 1)[0] for line in cb]
    assert a["status_counts"] == b["status_counts"] and a["cycles"] == b["cycles"] > 590


def test_the_cartesian_strategy_logs_what_it_dropped(tmp_path):
    """A strategy's own columns (``log_fields``) reach cycles.csv: the Cartesian strategy's
    dropped yaw is the stylus axis's component across the arm's vertical plane, recomputed
    here from the logged master joints through the Omni's URDF (Pinocchio: the stylus
    points along −y of the ``pen`` link), not from the strategy's own stylus geometry."""
    import math

    import numpy as np
    import pinocchio as pin

    from modelctl.kinematics.stylus import ViewFrame
    from modelctl.resources import shipped_urdf

    opts = SessionOptions(strategy="cartesian", duration=12.0, run_dir=tmp_path,
                          run_name="cart")
    with build_session(opts) as s:
        s.run()
    rows = list(csv.DictReader((tmp_path / "cart" / "cycles.csv").open()))
    assert {"strategy_dropped_yaw", "strategy_sigma5", "strategy_slowdown"} <= set(rows[0])
    omni = pin.buildModelFromUrdf(str(shipped_urdf("phantom_omni.urdf")))
    data = omni.createData()
    pen = omni.getFrameId("pen")
    view = ViewFrame()                        # the shipped view: yaw 0, pitch 0
    checked = 0
    for prev, r in zip(rows[:-1:7], rows[1::7], strict=True):
        if float(r["engaged"]) != 1.0 or float(prev["engaged"]) != 1.0:
            continue
        t = [float(r[f"master_j{i}"]) for i in range(1, 7)]
        q = np.array([t[0], t[1], t[2] - t[1], t[3], t[4], t[5]])
        pin.framesForwardKinematics(omni, data, q)
        d = view.apply(tuple(float(v) for v in -data.oMf[pen].rotation[:, 1]))
        q1 = float(prev["strategy_q1"])       # the last command, as the strategy had it
        want = math.asin(max(-1.0, min(1.0, -math.sin(q1) * d[0] + math.cos(q1) * d[1])))
        assert float(r["strategy_dropped_yaw"]) == pytest.approx(want, abs=0.02)
        checked += 1
    assert checked > 50
    engaged = [r for r in rows if float(r["engaged"]) == 1.0]
    sigma = np.array([float(r["strategy_sigma5"]) for r in engaged])
    slow = np.array([float(r["strategy_slowdown"]) for r in engaged])
    assert np.isfinite(sigma).all() and (sigma >= 0).all()
    assert ((slow > 0) & (slow <= 1)).all()
