"""``modelctl teleop`` from the command line: the summary, JSON, and bad input (one line,
exit 2, no run folder left behind)."""

from __future__ import annotations

import json

import pytest

from modelctl.cli import main


def test_a_short_session_prints_its_summary_as_json(tmp_path, capsys):
    code = main(["teleop", "--master", "sim", "--duration", "1", "--runs", str(tmp_path),
                 "--json"])
    out = json.loads(capsys.readouterr().out)
    assert code == 0
    for key in ("cycles", "duration_s", "wires_cut", "wrong_wires_cut", "stations_lost",
                "status_counts", "unsafe_commands", "min_table_clearance_m",
                "min_self_distance_m", "cycle_compute_us", "deadline_misses", "halt"):
        assert key in out
    assert abs(out["cycles"] - 101) <= 1 and out["halt"] is None and out["unsafe_commands"] == 0
    assert set(out["cycle_compute_us"]) == {"median", "p99", "max"}
    run = tmp_path / out["run_dir"].split("/")[-1]
    assert (run / "summary.json").exists() and (run / "cycles.csv").exists()


def test_the_text_summary(tmp_path, capsys):
    assert main(["teleop", "--master", "sim", "--duration", "0.5", "--no-log",
                 "--quiet"]) == 0
    out = capsys.readouterr().out
    assert "unsafe commands   0" in out and "wires cut" in out


@pytest.mark.parametrize(("args", "needle"), [
    (["--strategy", "nope"], "unknown strategy 'nope'"),
    (["--master", "joystick"], "unknown master"),
    (["--master", "replay:/nonexistent/file.csv"], "file.csv"),
    (["--arm", "ESD:2,1000"], "ESD"),
    (["--rate", "5000"], "rate"),
    (["--scene", "/nonexistent/x.scene.toml"], "scene"),
    (["--duration", "-3"], "duration"),
])
def test_bad_input_is_one_line_and_exit_2(tmp_path, capsys, args, needle):
    code = main(["teleop", "--runs", str(tmp_path / "runs"), *args])
    err = capsys.readouterr().err.strip()
    assert code == 2
    assert needle in err and len(err.splitlines()) == 1
    assert not (tmp_path / "runs").exists()


def test_damper_flag_reaches_the_guard(capsys):
    """--damper puts the velocity damper into the guard (the summary's setup says so);
    without the flag the file's [damper] enabled (off) holds."""
    for flags, expected in (([], False), (["--damper"], True), (["--no-damper"], False)):
        assert main(["teleop", "--master", "sim", "--duration", "0.2", "--no-log", "--quiet",
                     "--json", *flags]) == 0
        out = json.loads(capsys.readouterr().out)
        assert out["setup"]["damper"] is expected
        assert ("damper" in out["min_guard_margin"]) is expected
