"""``modelctl operator`` knows whether the arm's side hears it: nothing listening, another
CA's certificates, a name the arm's access list does not allow, and an arm's station that
vanishes each end in one line on stderr and exit 1; a connected run still exits 0."""

from __future__ import annotations

import json
import math
import re
import subprocess
import sys
import threading
import time
from collections.abc import Iterator
from pathlib import Path
from typing import Any

import numpy as np
import pytest

from modelctl.clock import RealClock
from modelctl.net.link import open_session
from modelctl.net.master import ZenohMaster
from modelctl.net.messages import ArmState, StateEncoder

from .conftest import arm_session, free_port, tcp_link, tls_link

pytestmark = pytest.mark.filterwarnings("ignore::DeprecationWarning")

PREFIX = "modelctl operator: "


def _operator(*args: str, timeout: float = 40.0) -> tuple[int, dict[str, Any], list[str]]:
    """Run the operator's station (the simulated Omni, a summary in JSON, at most 20 s);
    returns its exit code, its summary and the lines it wrote on stderr itself (not
    Zenoh's log)."""
    r = subprocess.run([sys.executable, "-m", "modelctl", "operator", "--master", "sim",
                        "--json", "--rate", "200", "--duration", "20", *args],
                       capture_output=True, text=True, timeout=timeout, check=False)
    ours = [ln for ln in r.stderr.splitlines() if ln.startswith(PREFIX)]
    return r.returncode, json.loads(r.stdout), ours


def _seconds(line: str, word: str) -> float:
    m = re.search(rf"{word} (\d+\.\d) s", line)
    assert m is not None, line
    return float(m.group(1))


@pytest.fixture
def tls_arm(certs: Path) -> Iterator[tuple[int, ZenohMaster]]:
    """The arm's side of the link (its network master: TLS, the access list) listening."""
    port = free_port()
    m = ZenohMaster(RealClock(), tls_link(port, True, certs / "good", "arm"))
    try:
        yield port, m
    finally:
        m.close()


@pytest.mark.parametrize("argv", [["--state-timeout", "0"], ["--connect-timeout", "-1"]])
def test_bad_timeouts_are_one_line_and_exit_2(argv: list[str],
                                              capsys: pytest.CaptureFixture[str]) -> None:
    from modelctl.cli import main

    assert main(["operator", *argv]) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and "must be a positive number of seconds" in err[0]


def test_no_arm_listening() -> None:
    port = free_port()
    ep = f"tcp/127.0.0.1:{port}"
    code, out, ours = _operator("--connect", ep, "--connect-timeout", "1")
    assert code == 1 and out["stopped"] == "not_connected"
    assert out["states_received"] == 0 and out["readings_published"] > 0
    assert len(ours) == 1 and ours[0] == PREFIX + out["problem"]
    line = ours[0]
    assert f"no state from the arm's station at {ep}" in line
    assert 1.0 <= _seconds(line, "within") < 20.0          # the timeout, not --duration
    assert "nothing answers there (Zenoh: " in line and "Connection refused" in line
    assert f"check that the arm's station runs (modelctl teleop --master zenoh --listen {ep})" \
        in line


def test_another_cas_certificates_are_refused(tls_arm: tuple[int, ZenohMaster],
                                              certs: Path) -> None:
    port, arm = tls_arm
    code, out, ours = _operator("--connect", f"tls/127.0.0.1:{port}", "--tls",
                                str(certs / "other"), "--state-timeout", "1",
                                "--connect-timeout", "30")
    assert code == 1 and out["stopped"] == "not_connected"
    assert len(ours) == 1
    line = ours[0]
    assert _seconds(line, "within") < 20.0                 # refused: no need to wait longer
    assert "refused the connection in the handshake (Zenoh: " in line
    assert "certificate" in line.split("(Zenoh: ")[1].split(")")[0].lower()
    assert "check that ca.pem of --tls is the CA that signed the arm's certificate" in line
    assert arm.received == 0


def test_a_name_the_access_list_does_not_allow(tls_arm: tuple[int, ZenohMaster],
                                               certs: Path) -> None:
    port, arm = tls_arm
    code, out, ours = _operator("--connect", f"tls/127.0.0.1:{port}", "--tls",
                                str(certs / "good"), "--identity", "intruder",
                                "--state-timeout", "1", "--connect-timeout", "30")
    assert code == 1 and out["stopped"] == "not_connected"
    assert len(ours) == 1
    line = ours[0]
    assert _seconds(line, "within") < 20.0
    assert "accepted the TLS connection but shares nothing with this station" in line
    assert "access control refuses the certificate's common name 'intruder'" in line
    assert "--operator-cn" in line
    assert arm.received == 0


def _arm_state(seq: int) -> ArmState:
    nan = math.nan
    return ArmState(seq, time.monotonic(), 0.02 * seq, seq, 0, 0, 0, -1, nan, nan, nan, nan,
                    nan, 0, 0, 0, 0, q_meas=np.zeros(5), q_sent=np.zeros(5),
                    tip=np.zeros(3), margins=np.zeros(2), progress=b"", black_cut=b"")


def test_an_arm_station_that_vanishes_is_a_lost_link() -> None:
    """A peer that subscribes to the readings and publishes arm states for 1.5 s, then
    closes its session without the session's end (a station that died)."""
    port = free_port()
    link = tcp_link(port, True)
    s = open_session(link)
    heard = []
    s.declare_subscriber(link.key("master"), lambda sample: heard.append(1))
    pub = s.declare_publisher(link.key("arm/state"))
    enc = StateEncoder(5, 2, 0)

    def publish() -> None:
        t_end = time.monotonic() + 1.5
        k = 0
        while time.monotonic() < t_end:
            pub.put(enc.encode(_arm_state(k)))
            k += 1
            time.sleep(0.02)
        s.close()

    th = threading.Thread(target=publish, daemon=True)
    try:
        th.start()
        code, out, ours = _operator("--connect", f"tcp/127.0.0.1:{port}", "--state-timeout",
                                    "1", "--connect-timeout", "30")
    finally:
        th.join(10.0)
    assert heard                                           # it was connected
    assert code == 1 and out["stopped"] == "link_lost" and out["states_received"] > 0
    assert len(ours) == 1
    line = ours[0]
    assert line.startswith(PREFIX + f"link lost: no state from the arm's station at "
                           f"tcp/127.0.0.1:{port} for ")
    assert 1.0 <= _seconds(line, "for") < 20.0
    assert "the connection closed" in line


def test_a_connected_run_exits_0(tmp_path: Path, certs: Path) -> None:
    """The arm's station on TLS (the simulated arm); the operator with the right
    certificate: it gets the state, stops at the arm's end, exit 0 and no line of its own."""
    port = free_port()
    session = arm_session(tls_link(port, True, certs / "good", "arm"), tmp_path, duration=1.0)
    master = session.loop.p.master
    try:
        op = subprocess.Popen([sys.executable, "-m", "modelctl", "operator", "--master", "sim",
                               "--json", "--rate", "200", "--connect", f"tls/127.0.0.1:{port}",
                               "--tls", str(certs / "good"), "--connect-timeout", "30",
                               "--duration", "40"],
                              stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
        try:
            t_end = time.monotonic() + 30.0
            while master.received == 0 and time.monotonic() < t_end and op.poll() is None:
                time.sleep(0.05)
            summary = session.run()
            stdout, stderr = op.communicate(timeout=30)
        finally:
            op.kill()
    finally:
        session.close()
    assert summary["halt"] is None, summary["halt"]          # else the operator exits 1 for it
    assert summary["net"]["accepted"] > 0
    out = json.loads(stdout)
    assert op.returncode == 0, stderr[-2000:]
    assert out["stopped"] == "arm_ended" and out["problem"] is None
    assert out["states_received"] > 0 and out["arm_end"]["end"] == "duration"
    assert not [ln for ln in stderr.splitlines() if ln.startswith(PREFIX)]
