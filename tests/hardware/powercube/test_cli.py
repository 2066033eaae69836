"""``modelctl sim-arm``: runs, and bad input ends in one line and exit code 2."""

from __future__ import annotations

import pytest

import modelctl.cli as cli


@pytest.fixture(autouse=True)
def only_sim_arm(monkeypatch: pytest.MonkeyPatch) -> None:
    # the other sub-commands belong to other issues; this file tests sim-arm alone
    monkeypatch.setattr(cli, "COMMANDS", ("sim_arm",))


def test_listed_in_commands() -> None:
    import importlib

    real = importlib.reload(importlib.import_module("modelctl.cli"))
    assert "sim_arm" in real.COMMANDS


def test_serve_for_a_moment(capsys: pytest.CaptureFixture[str]) -> None:
    assert cli.main(["sim-arm", "--channel", "cli-test", "--duration", "0.1"]) == 0
    out = capsys.readouterr().out
    assert "modules [1, 2, 3, 4, 5] + gripper 6" in out and "handled" in out


def test_demo(capsys: pytest.CaptureFixture[str]) -> None:
    assert cli.main(["sim-arm", "--channel", "cli-demo", "--demo"]) == 0
    out = capsys.readouterr().out
    assert "Appendix 1 move to [0.5233, 0.785" in out
    assert "cyclic stream: 200 cycles" in out and "reopened to 60.0 mm" in out


@pytest.mark.parametrize(
    ("argv", "message"),
    [
        (["--interface", "socketcan", "--channel", "nosuchcan9"], "could not open python-can"),
        (["--interface", "nosuch"], "python-can has no interface 'nosuch'"),
        (["--joints", "1,x"], "--joints '1,x' is not a comma-separated list"),
        (["--gripper", "40"], "module ids must be 1…31"),
        (["--bitrate", "300"], "not one the modules support"),
    ],
)
def test_bad_input_is_one_line_and_exit_2(argv: list[str], message: str,
                                          capsys: pytest.CaptureFixture[str]) -> None:
    assert cli.main(["sim-arm", "--duration", "0", *argv]) == 2
    err = capsys.readouterr().err
    assert message in err
    assert err.count("\n") == 1 and "Traceback" not in err
