"""``modelctl guard``: one command through the safety guard at the terminal."""

from __future__ import annotations

import json
import subprocess
import sys

import pytest

from modelctl.cli import main


def test_accepted_exits_0(capsys):
    assert main(["guard", "--q", "0.2", "-0.6", "0.6", "0.3", "0.1", "--json"]) == 0
    out = json.loads(capsys.readouterr().out)
    assert out["status"] == "accepted" and out["sent"] == out["command"]
    assert set(out["margins"]) == {"joint_limits", "velocity", "table", "self_collision"}


def test_rejected_exits_1_and_holds(capsys):
    code = main(["guard", "--q", "0", "-0.597", "0.28", "1.6", "0", "--json"])
    out = json.loads(capsys.readouterr().out)
    assert code == 1
    assert out["status"] == "rejected_table" and out["rule"] == "table"
    assert out["sent"] == out["from"]


def test_projection_from_the_command_line(capsys):
    args = ["guard", "--from", "0", "-0.597", "0.28", "1.516", "0",
            "--q", "0", "-0.55", "0.28", "1.516", "0", "--dt", "0.5", "--json"]
    assert main([*args, "--no-qp"]) == 1
    assert json.loads(capsys.readouterr().out)["status"] == "rejected_table"
    assert main([*args, "--qp", "--solver", "daqp"]) == 0
    out = json.loads(capsys.readouterr().out)
    assert out["status"] == "projected" and out["qp"] is True
    assert out["margins"]["table"] >= 0


@pytest.mark.parametrize("args, fragment", [
    (["guard", "--q", "0", "0", "nan", "0", "0"], "non-finite values for joint3"),
    (["guard", "--q", "0", "0", "0"], "needs 5 joint values"),
    (["guard", "--q", "0", "0", "0", "0", "0", "--dt", "inf"], "is not a finite number"),
    (["guard", "--q", "0", "0", "0", "0", "0", "--qp", "--solver", "nope"], "not installed"),
])
def test_bad_input_exits_2_with_one_line(args, fragment):
    res = subprocess.run([sys.executable, "-m", "modelctl", *args], capture_output=True,
                         text=True, timeout=60)
    assert res.returncode == 2, res
    assert len(res.stderr.strip().splitlines()) == 1 and fragment in res.stderr
