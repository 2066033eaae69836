"""Security of the link: loopback by default, mutual TLS and an access control list across
machines. An unauthenticated or unauthorised publisher never moves the arm."""

from __future__ import annotations

import time
from pathlib import Path
from typing import Any

import numpy as np
import pytest

from hardware.masters import HOME
from modelctl.clock import RealClock
from modelctl.errors import InputError
from modelctl.net.link import Endpoint, LinkOptions, open_session, parse_endpoint, zenoh_config
from modelctl.net.master import ZenohMaster
from modelctl.net.messages import encode_reading
from modelctl.seams import CUT, DEADMAN

from .conftest import arm_session, free_port, operator_thread, tcp_link, tls_link

pytestmark = pytest.mark.filterwarnings("ignore::DeprecationWarning")


def test_endpoints_are_checked() -> None:
    assert parse_endpoint("tcp/127.0.0.1:7447").loopback
    assert parse_endpoint("tls/[::1]:7447").loopback
    assert not parse_endpoint("tls/10.0.0.2:7447").loopback
    for bad in ("127.0.0.1:7447", "udp/127.0.0.1:7447", "tcp/127.0.0.1", "tcp/h:0",
                "tcp/h:99999", "tcp/:7447"):
        with pytest.raises(InputError):
            parse_endpoint(bad)


def test_plain_tcp_only_on_loopback_and_tls_needs_certificates() -> None:
    with pytest.raises(InputError, match="this machine only"):
        LinkOptions(Endpoint("tcp", "0.0.0.0", 7447), listen=True)
    with pytest.raises(InputError, match="this machine only"):
        LinkOptions(Endpoint("tcp", "192.168.1.5", 7447), listen=False)
    with pytest.raises(InputError, match="certificate set"):
        LinkOptions(Endpoint("tls", "192.168.1.5", 7447), listen=True)


def test_default_config_binds_loopback_and_does_not_scout() -> None:
    arm = zenoh_config(LinkOptions(parse_endpoint("tcp/127.0.0.1:7447"), listen=True))
    assert arm["listen"]["endpoints"] == ["tcp/127.0.0.1:7447"]
    assert arm["connect"]["endpoints"] == []
    assert arm["scouting"]["multicast"]["enabled"] is False
    op = zenoh_config(LinkOptions(parse_endpoint("tcp/127.0.0.1:7447"), listen=False))
    assert op["listen"]["endpoints"] == []               # the operator listens nowhere
    assert "access_control" not in op


def test_tls_listener_allows_only_the_operator(certs: Path) -> None:
    cfg = zenoh_config(tls_link(7447, True, certs / "good", "arm"))
    tls = cfg["transport"]["link"]["tls"]
    assert tls["enable_mtls"] is True and tls["verify_name_on_connect"] is True
    acl = cfg["access_control"]
    assert acl["enabled"] and acl["default_permission"] == "deny"
    assert acl["subjects"] == [{"id": "operator", "cert_common_names": ["operator"]}]


def _publish(link: LinkOptions, n: int = 60) -> int:
    """Publish ``n`` readings with the deadman and the cut pressed and the stylus far from
    home; returns how many were put (a session that cannot open puts none)."""
    import zenoh

    try:
        s = open_session(link)
    except InputError:
        return 0
    try:
        pub = s.declare_publisher(link.key("master"),
                                  congestion_control=zenoh.CongestionControl.DROP)
        time.sleep(0.4)
        j = np.array(HOME) + 0.5
        for k in range(n):
            pub.put(encode_reading(10 ** 6 + k, time.monotonic(), j, DEADMAN | CUT))
            time.sleep(0.005)
        time.sleep(0.2)
    finally:
        s.close()
    return n


@pytest.fixture
def tls_master(certs: Path) -> Any:
    port = free_port()
    m = ZenohMaster(RealClock(), tls_link(port, True, certs / "good", "arm"))
    m.port = port
    yield m
    m.close()


def test_authorised_operator_gets_through(tls_master: Any, certs: Path) -> None:
    # the positive control of the intruder tests: the same publisher with the right identity
    _publish(tls_link(tls_master.port, False, certs / "good", "operator"))
    assert tls_master.accepted > 0


@pytest.mark.parametrize("who", ["no_tls", "other_ca", "wrong_name"])
def test_intruder_is_refused(tls_master: Any, certs: Path, who: str) -> None:
    port = tls_master.port
    if who == "no_tls":
        link = tcp_link(port, False)                     # plain tcp to the tls port
    elif who == "other_ca":
        link = tls_link(port, False, certs / "other", "operator")   # same name, other CA
    else:
        link = tls_link(port, False, certs / "good", "intruder")    # right CA, wrong name
    _publish(link)
    assert tls_master.received == 0 and tls_master.accepted == 0
    ms = tls_master.read()
    assert not ms.buttons and np.allclose(ms.joints, HOME)


def test_intruder_never_moves_the_arm(tmp_path: Path, certs: Path, replay_file: Path) -> None:
    """A whole arm's station on TLS; an intruder with the CA's certificate but the wrong
    name and one with another CA's publish a pressed deadman for the whole session."""
    port = free_port()
    session = arm_session(tls_link(port, True, certs / "good", "arm"), tmp_path,
                          duration=2.0)
    try:
        q0 = session.loop.p.arm.read().q.copy()
        with operator_thread(tls_link(port, False, certs / "good", "intruder"), replay_file), \
                operator_thread(tls_link(port, False, certs / "other", "operator"),
                                replay_file):
            s = session.run()
        q1 = session.loop.p.arm.read().q.copy()
    finally:
        session.close()
    assert s["net"]["received"] == 0
    assert set(s["status_counts"]) == {"released"}
    assert s["cuts"] == 0 and s["unsafe_commands"] == 0
    assert np.abs(q1 - q0).max() < 1e-9


def test_garbage_on_loopback_is_refused(tmp_path: Path) -> None:
    """Plain tcp on loopback has no authentication: whatever arrives is still checked."""
    import zenoh

    port = free_port()
    m = ZenohMaster(RealClock(), tcp_link(port, True))
    s = open_session(tcp_link(port, False))
    try:
        pub = s.declare_publisher("modelctl/master")
        time.sleep(0.4)
        good = encode_reading(1, time.monotonic(), np.array(HOME), DEADMAN)
        bad_nan = encode_reading(2, time.monotonic(), np.full(6, np.nan), DEADMAN)
        bad_buttons = encode_reading(3, time.monotonic(), np.array(HOME), 0xFF)
        for payload in (b"hello", good[:-1], good[:2] + b"\x07" + good[3:], bad_nan,
                        bad_buttons):
            pub.put(payload)
        time.sleep(0.3)
        assert m.refused == 5 and m.accepted == 0
        pub.put(good)
        pub.put(good)                                     # a replayed reading
        time.sleep(0.3)
        assert m.accepted == 1 and m.dropped == 1
    finally:
        s.close()
        m.close()
    del zenoh


_LISTENER = """
import json, sys, time
from pathlib import Path
from modelctl.clock import RealClock
from modelctl.net.link import Endpoint, LinkOptions, TlsFiles
from modelctl.net.master import ZenohMaster
link = LinkOptions(Endpoint("tls", "127.0.0.1", int(sys.argv[1])), listen=True,
                   tls=TlsFiles.in_dir(Path(sys.argv[2]), "arm"))
m = ZenohMaster(RealClock(), link)
print("ready", flush=True)
time.sleep(float(sys.argv[3]))
print(json.dumps({"received": m.received, "accepted": m.accepted}), flush=True)
m.close()
"""


def test_refusals_are_logged_by_the_arm_station(certs: Path) -> None:
    """The arm's station in its own process: the intruders' refusals are in its log (Zenoh's,
    on stderr: the TLS alert of a peer without a valid certificate, and the access
    control's refusal of a peer with the wrong name; the other CA's peer is refused in the
    handshake)."""
    import json
    import subprocess
    import sys

    port = free_port()
    p = subprocess.Popen([sys.executable, "-c", _LISTENER, str(port), str(certs / "good"),
                          "4.0"], stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
    try:
        assert p.stdout is not None
        assert p.stdout.readline().strip() == "ready"
        _publish(tls_link(port, False, certs / "good", "intruder"), n=20)
        _publish(tls_link(port, False, certs / "other", "operator"), n=20)
        out, err = p.communicate(timeout=30)
    finally:
        p.kill()
    counts = json.loads(out.strip().splitlines()[-1])
    assert counts == {"received": 0, "accepted": 0}
    log = out + err                                       # Zenoh logs on descriptor 1
    assert "did not match any configured ACL subject" in log
