"""``modelctl view`` and ``modelctl teleop --view`` at the command line: bad input is one line
and exit 2, loopback by default, a warning for any other address."""

from __future__ import annotations

import io
import socket
import subprocess
import sys
from pathlib import Path

import pytest

from modelctl.cli import main
from modelctl.errors import InputError
from modelctl.view.server import DEFAULT_HOST, check_address, is_loopback
from tests.modelctl.conftest import free_port, listening_addresses


def _one_line_error(capsys: pytest.CaptureFixture[str]) -> str:
    err = capsys.readouterr().err
    assert len(err.strip().splitlines()) == 1, err
    return err


def test_loopback_by_default_and_a_warning_for_other_addresses() -> None:
    assert DEFAULT_HOST == "127.0.0.1"
    for host in ("127.0.0.1", "127.0.0.2", "::1", "localhost"):
        assert is_loopback(host)
    for host in ("0.0.0.0", "192.168.1.10", "::", "example.org"):
        assert not is_loopback(host)
    quiet = io.StringIO()
    check_address("127.0.0.1", free_port(), quiet)
    assert quiet.getvalue() == ""
    loud = io.StringIO()
    check_address("0.0.0.0", free_port(), loud)         # binds and releases, no traffic
    assert "anyone on that network can watch" in loud.getvalue()


def test_a_taken_port_or_a_bad_port_is_refused() -> None:
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        s.listen()
        port = s.getsockname()[1]
        with pytest.raises(InputError, match="cannot listen"):
            check_address("127.0.0.1", port, None)
    with pytest.raises(InputError, match="not a TCP port"):
        check_address("127.0.0.1", 70000, None)


def test_view_refuses_bad_run_folders(tmp_path: Path, short_run: Path,
                                      capsys: pytest.CaptureFixture[str]) -> None:
    assert main(["view", str(tmp_path / "missing")]) == 2
    assert "no such run folder" in _one_line_error(capsys)
    (tmp_path / "cycles.csv").write_text("a,b\n1,2\n")
    assert main(["view", str(tmp_path)]) == 2
    assert "not a modelctl run log" in _one_line_error(capsys)
    # the run had stations; without them the scene does not match
    assert main(["view", str(short_run), "--no-scene", "--port", str(free_port())]) == 2
    assert "are not the scene's" in _one_line_error(capsys)


def test_teleop_host_needs_view(capsys: pytest.CaptureFixture[str]) -> None:
    assert main(["teleop", "--host", "0.0.0.0", "--no-log"]) == 2
    assert "add --view" in _one_line_error(capsys)


def test_view_serves_on_loopback_and_stops_by_itself(short_run: Path) -> None:
    port = free_port()
    proc = subprocess.Popen([sys.executable, "-m", "modelctl", "view", str(short_run),
                             "--port", str(port), "--for", "1"], stdout=subprocess.PIPE,
                            stderr=subprocess.PIPE, text=True)
    line = proc.stdout.readline()  # type: ignore[union-attr]
    assert f"http://127.0.0.1:{port}/" in line
    assert listening_addresses(port) == {"127.0.0.1"}
    out, err = proc.communicate(timeout=60)
    assert proc.returncode == 0, err
    assert "viser" not in line + out                        # no banner on stdout


def test_teleop_view_runs_the_session_with_the_live_view() -> None:
    import json

    port = free_port()
    proc = subprocess.run([sys.executable, "-m", "modelctl", "teleop", "--view", "--port",
                           str(port), "--duration", "0.5", "--no-log", "--json"],
                          capture_output=True, text=True, timeout=300, stdin=subprocess.DEVNULL)
    assert proc.returncode == 0, proc.stderr
    assert f"live view at http://127.0.0.1:{port}/" in proc.stderr
    summary = json.loads(proc.stdout)                       # stdout is the JSON alone
    assert summary["cycles"] >= 50 and summary["halt"] is None
