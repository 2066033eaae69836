"""``modelctl fk`` and ``modelctl ik`` at the terminal."""

from __future__ import annotations

import json
import subprocess
import sys

import numpy as np
import pytest

from modelctl.cli import main
from modelctl.kinematics import schunk


def test_fk_json_matches_the_closed_form(capsys):
    q = [0.3, -0.2, 0.5, 0.4, 0.1]
    assert main(["fk", "--q", *map(str, q), "--json"]) == 0
    out = json.loads(capsys.readouterr().out)
    np.testing.assert_allclose(out["frames"]["tcp"]["position"], schunk.position(q), atol=1e-12)
    np.testing.assert_allclose(out["frames"]["cutter_tip"]["position"], schunk.cutter_tip(q),
                               atol=1e-12)
    assert out["outside_limits"] == []


def test_fk_text(capsys):
    assert main(["fk", "--q", "0", "0", "0", "0", "0"]) == 0
    assert "tcp          x  0.722300" in capsys.readouterr().out


def test_ik_round_trip_json(capsys):
    assert main(["ik", "--position", "0.4", "0.1", "0.1", "--approach", "0.9", "--json"]) == 0
    out = json.loads(capsys.readouterr().out)
    np.testing.assert_allclose(schunk.position(out["q"]), [0.4, 0.1, 0.1], atol=1e-12)
    assert out["within_limits"] and out["model_position_residual_m"] < 1e-12


def test_ik_outside_limits_exits_1(capsys):
    """A high target with the tool pointing up needs q2 = -2.149 rad, beyond -1.97."""
    code = main(["ik", "--position", "0.05", "0", "0.9", "--approach", "-1.5", "--json"])
    out = json.loads(capsys.readouterr().out)
    assert code == 1
    assert out["within_limits"] is False and out["outside_limits"] == ["joint2"]
    assert out["q"][1] == pytest.approx(-2.149, abs=1e-3)


@pytest.mark.parametrize("args, fragment", [
    (["fk", "--q", "0", "0", "0", "0"], "needs 5 joint values"),
    (["fk", "--q", "0", "0", "nan", "0", "0"], "non-finite values for joint3"),
    (["fk", "--q", "0", "0", "0", "inf", "0"], "non-finite values for joint4"),
    (["ik", "--position", "3", "0", "0", "--approach", "0"], "out of reach"),
    (["ik", "--position", "nan", "0", "0", "--approach", "0"], "is not a finite number"),
    (["ik", "--position", "0.4", "0", "0.1", "--approach", "0", "--elbow", "left"],
     "invalid choice"),
])
def test_bad_input_is_one_line_and_exit_2(args, fragment):
    res = subprocess.run([sys.executable, "-m", "modelctl", *args], capture_output=True,
                         text=True, timeout=60)
    assert res.returncode == 2, res
    assert len(res.stderr.strip().splitlines()) == 1, res.stderr
    assert fragment in res.stderr and "Traceback" not in res.stderr
