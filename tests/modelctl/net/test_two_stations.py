"""The two stations as two processes on loopback, against the simulated arm: the scripted
operator at the operator's station sees the arm only through the state the arm's station
publishes, and drives it through the link, until the three red wires are cut (about 75 s
of real time)."""

from __future__ import annotations

import json
import subprocess
import sys
from pathlib import Path

import pytest

from modelctl.resources import ARM_URDF, shipped_urdf

from .conftest import free_port

pytestmark = pytest.mark.filterwarnings("ignore::DeprecationWarning")

#: the longest the arm's session may take, s (the task takes about 75 s in real time)
DURATION = 300.0


def _timing(out: str) -> str:
    """The scheduling and timing of a session that halted (its --json summary)."""
    try:
        s = json.loads(out)
    except ValueError:
        return ""
    keys = ("scheduling", "cycles", "deadline_misses", "cycle_us", "cycle_critical_us",
            "period_jitter_us")
    return "\n" + "; ".join(f"{k} {s.get(k)}" for k in keys)


def test_two_processes_scripted_operator(tmp_path: Path) -> None:
    # the shipped files and their shipped deadline settings
    urdf = shipped_urdf(ARM_URDF)
    port = free_port()
    ep = f"tcp/127.0.0.1:{port}"
    mc = [sys.executable, "-m", "modelctl"]
    arm = subprocess.Popen([*mc, "teleop", "--urdf", str(urdf), "--master", "zenoh",
                            "--listen", ep, "--duration", str(DURATION), "--json",
                            "--runs", str(tmp_path / "runs")],
                           stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
    op = subprocess.Popen([*mc, "operator", "--urdf", str(urdf), "--connect", ep, "--json",
                           "--rate", "500"],
                          stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
    try:
        arm_out, arm_err = arm.communicate(timeout=DURATION + 240)
        op_out, op_err = op.communicate(timeout=60)
    finally:
        arm.kill()
        op.kill()
    assert arm.returncode == 0, arm_err[-2000:] + _timing(arm_out)
    assert op.returncode == 0, op_err[-2000:]
    s = json.loads(arm_out)
    o = json.loads(op_out)
    # the arm's session: followed the operator over the link, safely, to its end
    assert s["end"] == "task_finished" and s["halt"] is None
    assert (s["wires_cut"], s["wrong_wires_cut"], s["stations_lost"]) == (3, 0, 0)
    assert s["unsafe_commands"] == 0 and s["commands_judged_by_monitor"] > 1000
    judged = sum(v for k, v in s["status_counts"].items() if k != "released")
    assert judged > 0.3 * s["cycles"]
    n = s["net"]
    assert n["accepted"] > 0.9 * n["received"] > 0 and n["refused"] == 0
    assert n["clock_offset_ms"] is not None and abs(n["clock_offset_ms"]) < 20.0
    # the operator's station: saw the arm's state, stopped at the arm's end
    assert o["stopped"] == "arm_ended" and o["states_received"] > 0.5 * s["cycles"]
    assert o["arm_end"]["end"] == "task_finished"
    assert o["arm_end"]["wires_cut"] == s["wires_cut"]
    # the cutter went where the operator took it: the run's measured tip moved
    run = Path(s["run_dir"])
    import numpy as np

    tips = np.genfromtxt(run / "cycles.csv", delimiter=",", names=True,
                         usecols=("tip_x", "tip_y", "tip_z"))
    xyz = np.stack([tips["tip_x"], tips["tip_y"], tips["tip_z"]], axis=1)
    assert np.linalg.norm(xyz.max(axis=0) - xyz.min(axis=0)) > 0.05
