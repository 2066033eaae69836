"""Set-up shared by the tests of modelctl's parts: a short run folder of the simulated loop."""

from __future__ import annotations

import socket
from pathlib import Path

import pytest

from modelctl.loop.session import SessionOptions, build_session


@pytest.fixture(scope="session")
def short_run(tmp_path_factory: pytest.TempPathFactory) -> Path:
    """A run folder of 2 s of loop time (the scripted operator's first probes: the arm
    moves, and near 1.6 s a station's fixture pushes back), written by the real session on
    the simulated arm with force feedback on."""
    runs = tmp_path_factory.mktemp("runs")
    with build_session(SessionOptions(duration=2.0, run_dir=runs, feedback=True,
                                      run_name="20261215-060000-ppc-seed0")) as session:
        summary = session.run()
    assert summary["cycles"] > 100
    assert session.run_dir is not None
    return session.run_dir


def free_port() -> int:
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        return int(s.getsockname()[1])


def listening_addresses(port: int) -> set[str]:
    """The local addresses of the sockets listening on TCP ``port`` (Linux /proc)."""
    out = set()
    for table, width in (("/proc/net/tcp", 8), ("/proc/net/tcp6", 32)):
        try:
            lines = Path(table).read_text().splitlines()[1:]
        except OSError:
            continue
        for line in lines:
            local, state = line.split()[1], line.split()[3]
            addr, p = local.split(":")
            if state != "0A" or int(p, 16) != port:
                continue
            if width == 8:
                out.add(".".join(str(int(addr[i:i + 2], 16)) for i in (6, 4, 2, 0)))
            else:
                out.add(addr)
    return out
