"""The simulated arm in its own process, on a loopcan wire between processes (real time).

:func:`start_arm_process` spawns a process that serves a :class:`~hardware.loopcan.Wire`
on a loopcan channel, with the simulated modules (:class:`~.node.SimNode`) as a node
inside it: every frame on the wire takes its exact bit time at the bit rate, every reply
comes ``latency`` after its request ended, and the modules move on the real clock. The
driver (the control loop's process) and the bus monitor (its own process) each open their
own ``can.Bus(interface="loopcan", channel=...)``: the same bytes and the same timing as on
a real arm, with no process able to stall another.

The modules' reply latency is not known for real PowerCube modules (reference §6.3: the
ESD back-end of libm5api works with a 2 ms reply timeout at 1 Mbit/s, so a request, its
processing and its reply fit in 2 ms); :data:`DEFAULT_LATENCY` takes 0.5 ms.

The process ends when its parent closes it (:meth:`ArmProcess.close`). If the parent dies
without closing it (a killed control loop), the modules stay on the wire for whoever is
still connected (the bus monitor, a test) and the process ends once the last handle has
left, so the arm can be seen to stand still.
"""

from __future__ import annotations

import contextlib
import itertools
import json
import os
import select
import signal
import subprocess
import sys
import time
from collections.abc import Sequence
from dataclasses import asdict
from typing import Any

from ...priority import raise_priority
from ..errors import PowerCubeError
from .module import ModuleSpec
from .node import SimNode

#: reply latency of a simulated module, s (see the module docstring)
DEFAULT_LATENCY = 0.0005
#: how far the simulated arm's wire runs ahead of the clock, s (:class:`~hardware.loopcan.
#: Wire`'s ``lookahead``): a control cycle's exchange with five modules ends within it, so
#: each process wakes once per exchange instead of once per frame
DEFAULT_LOOKAHEAD = 0.002
#: how long an orphaned simulated arm waits for its first handle, s
ORPHAN_GRACE = 5.0
_counter = itertools.count()


class ModulesOnWire:
    """A :class:`SimNode` as a local node of a :class:`~hardware.loopcan.Wire` (monotonic
    time for both its dynamics and its reply schedule)."""

    def __init__(self, node: SimNode) -> None:
        self.node = node

    def on_frame(self, arbitration_id: int, data: bytes, flags: int, t: float) -> None:
        from hardware.loopcan import frames

        self.node.receive(arbitration_id, data, t, t, is_error_frame=bool(flags & frames.ERROR),
                          is_remote_frame=bool(flags & frames.REMOTE),
                          is_extended_id=bool(flags & frames.EXTENDED))

    def next_due(self) -> float:
        return self.node.next_due

    def pop_due(self, t: float) -> tuple[int, bytes, int] | None:
        out = self.node.pop_due(t)
        if out is None:
            return None
        return out.arbitration_id, out.data, 4 if out.is_error_frame else 0


def wire_with_modules(channel: str, specs: Sequence[ModuleSpec], bitrate: int,
                      latency: float, lookahead: float = DEFAULT_LOOKAHEAD) -> Any:
    """A :class:`~hardware.loopcan.Wire` on ``channel`` carrying the simulated modules
    (raises ``OSError`` if the channel is taken)."""
    from hardware.loopcan import Wire

    node = SimNode(list(specs), time.monotonic(), latency=latency)
    return Wire(channel, bitrate, nodes=[ModulesOnWire(node)], lookahead=lookahead)


def serve(config: dict[str, Any], commands: Any, report: Any) -> None:
    """The simulated arm's process: ``config`` (channel, specs, bitrate, latency), the
    parent's commands on ``commands`` (a line ``stop``; end of file: the parent is gone),
    ``ready`` reported on ``report``."""
    signal.signal(signal.SIGINT, signal.SIG_IGN)  # Ctrl-C is the control loop's to handle
    try:
        wire = wire_with_modules(config["channel"], [ModuleSpec(**s) for s in config["specs"]],
                                 int(config["bitrate"]), float(config["latency"]),
                                 float(config.get("lookahead", DEFAULT_LOOKAHEAD)))
    except OSError as exc:
        report.write(f"error {exc}\n")
        report.flush()
        return
    if config.get("scheduling"):       # after the build: nothing slow runs at its priority
        raise_priority("wire", config["scheduling"])
    state: dict[str, float | None] = {"orphan_since": None}

    def on_parent(_obj: object) -> None:
        line = commands.readline()
        if not line:
            state["orphan_since"] = time.monotonic()
        elif line.strip() == "stop":
            wire.stop()

    def orphaned_and_alone() -> bool:
        since = state["orphan_since"]
        if since is None:
            return False
        return wire.clients == 0 and (wire.clients_seen > 0 or
                                      time.monotonic() - since > ORPHAN_GRACE)

    report.write(f"ready {os.getpid()}\n")
    report.flush()
    try:
        while not wire.stopped and not orphaned_and_alone():
            orphan = state["orphan_since"] is not None

            def until(orphan: bool = orphan) -> bool:
                return orphaned_and_alone() or (state["orphan_since"] is not None) != orphan

            wire.serve(until=until, extra=() if orphan else (commands,), on_extra=on_parent)
    finally:
        wire.close()


class ArmProcess:
    """A running simulated arm's process: its ``channel``, ``pid``; :meth:`close`."""

    def __init__(self, process: subprocess.Popen[str], channel: str, bitrate: int,
                 latency: float) -> None:
        self.process = process
        self.channel = channel
        self.bitrate = bitrate
        self.latency = latency
        self.pid: int = process.pid

    @property
    def alive(self) -> bool:
        return self.process.poll() is None

    def bus_config(self) -> dict[str, Any]:
        """The python-can configuration of a handle on this arm's wire."""
        return {"interface": "loopcan", "channel": self.channel, "bitrate": self.bitrate}

    def close(self, timeout: float = 2.0) -> None:
        """Stop the process (it releases the channel)."""
        stdin = self.process.stdin
        if stdin is not None:
            with contextlib.suppress(OSError, ValueError):
                stdin.write("stop\n")
                stdin.flush()
            with contextlib.suppress(OSError, ValueError):
                stdin.close()
        try:
            self.process.wait(timeout)
        except subprocess.TimeoutExpired:
            self.process.terminate()
            with contextlib.suppress(subprocess.TimeoutExpired):
                self.process.wait(timeout)
        if self.process.stdout is not None:
            self.process.stdout.close()


def start_arm_process(specs: Sequence[ModuleSpec], *, channel: str | None = None,
                      bitrate: int = 1_000_000, latency: float = DEFAULT_LATENCY,
                      scheduling: str | None = None, start_timeout: float = 30.0
                      ) -> ArmProcess:
    """Start the simulated arm's process on a fresh loopcan channel (or ``channel``) and
    wait until its wire listens; ``scheduling``: the policy it asks for
    (:mod:`hardware.priority`, role ``wire``; None: none)."""
    if channel is None:
        channel = f"modelctl-arm-{os.getpid()}-{next(_counter)}"
    config = {"channel": channel, "specs": [asdict(s) for s in specs], "bitrate": bitrate,
              "latency": latency, "scheduling": scheduling}
    proc = subprocess.Popen([sys.executable, "-m", __name__], stdin=subprocess.PIPE,
                            stdout=subprocess.PIPE, text=True, bufsize=1)
    assert proc.stdin is not None and proc.stdout is not None
    proc.stdin.write(json.dumps(config) + "\n")
    proc.stdin.flush()
    ready, _, _ = select.select((proc.stdout,), (), (), start_timeout)
    line = proc.stdout.readline() if ready else ""
    if not line.startswith("ready"):
        proc.kill()
        proc.wait()
        why = (line[len("error "):].strip() if line.startswith("error") else
               f"it did not start within {start_timeout:g} s" if not ready else
               f"it ended at start (exit code {proc.returncode})")
        raise PowerCubeError(f"the simulated arm's process could not start: {why}")
    return ArmProcess(proc, channel, bitrate, latency)


def main() -> None:
    """``python -m hardware.powercube.sim.process``: the configuration as one JSON line on
    standard input, then the parent's commands."""
    config = json.loads(sys.stdin.readline())
    serve(config, sys.stdin, sys.stdout)


if __name__ == "__main__":
    main()
