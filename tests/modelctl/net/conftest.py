"""Helpers of the network tests: free loopback ports, certificate sets, a replayed operator,
an arm's session with the network as its master, and an operator's station in a thread."""

from __future__ import annotations

import contextlib
import math
import socket
import threading
from collections.abc import Iterator
from pathlib import Path
from typing import Any

import numpy as np
import pytest

from hardware.masters import HOME, ReplayMaster, write_replay_csv
from modelctl.clock import RealClock
from modelctl.loop.session import SessionOptions, build_session
from modelctl.net.faults import FaultPlan
from modelctl.net.link import Endpoint, LinkOptions, TlsFiles
from modelctl.net.publisher import OperatorStation
from modelctl.net.settings import NetSettings
from modelctl.seams import DEADMAN


def free_port() -> int:
    with socket.socket(socket.AF_INET, socket.SOCK_STREAM) as s:
        s.bind(("127.0.0.1", 0))
        return int(s.getsockname()[1])


@pytest.fixture(scope="session")
def certs(tmp_path_factory: pytest.TempPathFactory) -> Path:
    """One set (arm, operator, intruder: all signed by the CA) and a second CA's set."""
    from modelctl.net.certs import create_cert_set

    root = tmp_path_factory.mktemp("certs")
    create_cert_set(root / "good", identities=("arm", "operator", "intruder"), days=2)
    create_cert_set(root / "other", identities=("arm", "operator"), days=2,
                    ca_name="another CA")
    return root


@pytest.fixture(scope="session")
def replay_file(tmp_path_factory: pytest.TempPathFactory) -> Path:
    """A hand that takes the stylus, presses the deadman at 0.2 s and sweeps the waist
    ±0.15 rad at 0.5 Hz, 10 s (replayed in a loop)."""
    path = tmp_path_factory.mktemp("replay") / "sweep.csv"
    rows = []
    home = np.array(HOME)
    for k in range(1001):
        t = k * 0.01
        j = home.copy()
        j[0] += 0.15 * math.sin(2 * math.pi * 0.5 * t)
        rows.append((t, j, DEADMAN if t >= 0.2 else 0))
    write_replay_csv(path, rows)
    return path


def tcp_link(port: int, listen: bool) -> LinkOptions:
    return LinkOptions(Endpoint("tcp", "127.0.0.1", port), listen=listen)


def tls_link(port: int, listen: bool, folder: Path, identity: str) -> LinkOptions:
    return LinkOptions(Endpoint("tls", "127.0.0.1", port), listen=listen,
                       tls=TlsFiles.in_dir(folder, identity))


def arm_session(link: LinkOptions, run_dir: Path, net: NetSettings | None = None,
                duration: float = 3.0) -> Any:
    """The arm's station (simulated arm and bus monitor in their own processes, no scene)
    at 50 Hz, with the shipped deadline settings."""
    s = build_session(SessionOptions(master="zenoh", listen=link, net=net or NetSettings(),
                                     no_scene=True, duration=duration, rate_hz=50.0,
                                     run_dir=run_dir, run_name="arm"))
    s.loop.p.task = None          # free motion: no task that is finished at once
    return s


@contextlib.contextmanager
def operator_thread(link: LinkOptions, replay: Path, faults: FaultPlan | None = None,
                    rate_hz: float = 250.0) -> Iterator[OperatorStation]:
    """An operator's station publishing the replay, in a thread, until the arm ends."""
    clock = RealClock()
    master = ReplayMaster(replay, clock=clock, loop=True)
    station = OperatorStation(master, link, clock=clock, rate_hz=rate_hz, faults=faults)
    th = threading.Thread(target=station.run, kwargs={"duration": 60.0}, daemon=True)
    th.start()
    try:
        yield station
    finally:
        station.stop()
        th.join(5.0)
        station.close()
        master.close()
