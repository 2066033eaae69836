"""The network commands' bad input: one line naming the problem and the fix, exit 2."""

from __future__ import annotations

from pathlib import Path

import pytest

from modelctl.cli import main


@pytest.mark.parametrize(("argv", "needle"), [
    (["teleop", "--master", "zenoh", "--listen", "tcp/10.1.2.3:7447"], "this machine only"),
    (["teleop", "--master", "zenoh", "--listen", "tls/10.1.2.3:7447"], "--tls DIR"),
    (["teleop", "--master", "zenoh", "--listen", "7447"], "not an endpoint"),
    (["teleop", "--master", "zenoh", "--hold-timeout", "2", "--halt-timeout", "1"],
     "hold first"),
    (["teleop", "--master", "zenoh", "--tls", "nowhere"], "ca.pem is missing"),
    (["teleop", "--master", "zenoh", "--key", "a/*"], "plain key prefix"),
    (["operator", "--connect", "tcp/192.168.0.9:7447"], "this machine only"),
    (["operator", "--fault-loss", "1.5"], "probability"),
    (["operator", "--fault-cut", "soon"], "AT,FOR"),
    (["operator", "--fault-delay", "10", "--fault-jitter", "20"], "at most the delay"),
    (["operator", "--rate", "0"], "--rate"),
])
def test_bad_input_is_one_line_and_exit_2(argv: list[str], needle: str,
                                          capsys: pytest.CaptureFixture[str]) -> None:
    assert main(argv) == 2
    err = capsys.readouterr().err.strip()
    assert needle in err and len(err.splitlines()) == 1


def test_certs_writes_a_set_and_refuses_to_overwrite(tmp_path: Path,
                                                     capsys: pytest.CaptureFixture[str]
                                                     ) -> None:
    d = tmp_path / "set"
    assert main(["certs", str(d), "--arm-host", "127.0.0.1", "--arm-host", "arm.local"]) == 0
    assert sorted(p.name for p in d.iterdir()) == sorted(
        ["ca.pem", "ca.key", "arm.pem", "arm.key", "operator.pem", "operator.key"])
    assert (d / "operator.key").stat().st_mode & 0o077 == 0     # keys: owner only
    capsys.readouterr()
    assert main(["certs", str(d)]) == 2
    assert "exist already" in capsys.readouterr().err
    assert main(["certs", str(tmp_path / "x"), "--arm-host", "a b"]) == 2
