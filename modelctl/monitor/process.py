"""The bus monitor in its own process: the second channel of a real-time session.

On the real clock the monitor must not share an interpreter with the control loop (a slow
judgement would cost the loop its deadlines, a stalled loop would stall the monitor).
:class:`MonitorProcess` starts ``python -m modelctl.monitor.process``: its own interpreter,
its own model and collision geometry built from the URDF, and its own bus handle
(``can.Bus`` on the same channel as the arm: loopcan, SocketCAN, ...), independent of the
loop's. It judges every frame as :class:`~modelctl.monitor.monitor.BusMonitor` does and
halts the modules with the HALT broadcast on the bus itself; the loop learns of it from the
bus (the driver sees the modules halted) and from the monitor's report (one JSON line per
violation on the process's standard output, read by :meth:`MonitorProcess.poll` without
blocking).

The monitor also watches the loop:

- the loop's process ends without stopping the monitor (killed, crashed): the pipe from
  it closes. The monitor broadcasts HALT, waits one step horizon, asks every module for its
  position twice, 50 ms apart, and says in one line on standard error whether the arm
  stands still (the loop is dead, so the monitor may talk to the modules);
- the loop falls silent (hangs) while the session runs: no command frame for
  ``silence_timeout``: HALT and a report.

Protocol with the parent: the configuration as one JSON line on standard input, ``stop``
on standard input to end (answered with a ``summary`` line); each line the monitor writes
is a JSON object with one key: ``ready``, ``violation``, ``silence``, ``summary``, ``error``.
"""

from __future__ import annotations

import contextlib
import json
import math
import os
import select
import signal
import subprocess
import sys
import threading
import time
from collections.abc import Sequence
from dataclasses import asdict, dataclass, field
from pathlib import Path
from typing import Any

from modelctl.errors import ModelctlError
from modelctl.monitor.monitor import Violation
from modelctl.seams import DeviceError

#: how long the parent waits for the monitor to build its model and say ready, s
START_TIMEOUT = 90.0
#: how long the monitor waits between the two position reads of the stand-still check, s
STILL_INTERVAL = 0.05


class MonitorProcessError(DeviceError):
    """The monitor's process could not start or ended unexpectedly."""


@dataclass(frozen=True)
class MonitorConfig:
    """Everything the monitor's process needs, as JSON-ready values."""

    urdf: str
    bus: dict[str, Any]
    joint_ids: tuple[int, ...]
    table_height: float | None
    #: (name, 4×4 pose as nested lists, size) per obstacle box
    obstacles: tuple[tuple[str, list[list[float]], list[float]], ...] = ()
    signs: tuple[int, ...] | None = None
    offsets: tuple[float, ...] | None = None
    halt_on_violation: bool = True
    #: no command frame for this long while the session runs: the loop hangs (HALT), s
    silence_timeout: float = 0.1
    #: where the monitor writes its final summary (JSON) if the loop dies; None: nowhere
    report_file: str | None = None
    #: the scheduling policy it asks for (hardware.priority, role "monitor"; None: none)
    scheduling: str | None = None
    extra: dict[str, Any] = field(default_factory=dict)


# -- the parent's side -------------------------------------------------------------------------


class MonitorProcess:
    """The bus monitor's process, seen from the control loop (see the module docstring).

    The loop reads the same attributes as of an in-process ``BusMonitor``:
    :attr:`unsafe_commands`, :attr:`violations`, :attr:`commands_judged`, the minimum
    distances; :meth:`poll` takes the reports that arrived (never blocks) and raises
    :class:`MonitorProcessError` if the process ended; :meth:`finish` stops it and reads
    its summary.
    """

    def __init__(self, config: MonitorConfig, start_timeout: float = START_TIMEOUT) -> None:
        self.config = config
        self.unsafe_commands = 0
        self.violations: list[Violation] = []
        self.silences: list[str] = []
        self.commands_judged = 0
        self.min_table_clearance = math.inf
        self.min_self_distance = math.inf
        self.min_obstacle_distance = math.inf
        self.summary_data: dict[str, Any] | None = None
        self._buf = b""
        self._finished = False
        self.proc = subprocess.Popen([sys.executable, "-m", __name__], stdin=subprocess.PIPE,
                                     stdout=subprocess.PIPE)
        assert self.proc.stdin is not None and self.proc.stdout is not None
        self._out = self.proc.stdout.fileno()
        os.set_blocking(self._out, False)
        self.proc.stdin.write((json.dumps(asdict(config)) + "\n").encode())
        self.proc.stdin.flush()
        deadline = time.monotonic() + start_timeout
        while True:
            for kind, value in self._lines(max(0.0, deadline - time.monotonic())):
                if kind == "ready":
                    self.pid = self.proc.pid
                    return
                if kind == "error":
                    self.close()
                    raise MonitorProcessError(f"the bus monitor could not start: {value}")
                self._take(kind, value)
            if self.proc.poll() is not None:
                raise MonitorProcessError(f"the bus monitor's process ended at start (exit "
                                          f"code {self.proc.returncode})")
            if time.monotonic() > deadline:
                self.close()
                raise MonitorProcessError(f"the bus monitor did not start within "
                                          f"{start_timeout:g} s; the machine may be overloaded")

    def _lines(self, timeout: float) -> list[tuple[str, Any]]:
        """Whole report lines available within ``timeout`` (0: only what is there)."""
        if timeout > 0 and b"\n" not in self._buf:
            select.select((self._out,), (), (), timeout)
        try:
            chunk = os.read(self._out, 65536)
        except BlockingIOError:
            chunk = None
        if chunk:
            self._buf += chunk
        out = []
        while b"\n" in self._buf:
            line, self._buf = self._buf.split(b"\n", 1)
            if line.strip():
                obj = json.loads(line)
                ((kind, value),) = obj.items()
                out.append((kind, value))
        if chunk == b"" and not out:
            out.append(("eof", None))
        return out

    def _take(self, kind: str, value: Any) -> None:
        if kind == "violation":
            self.unsafe_commands += 1
            self.violations.append(Violation(float(value["time"]), str(value["reason"]),
                                             tuple(value["configuration"])))
        elif kind == "silence":
            self.silences.append(str(value))
        elif kind == "summary":
            self.summary_data = value
            self.commands_judged = int(value.get("commands_judged", 0))
            self.unsafe_commands = max(self.unsafe_commands, int(value.get("unsafe_commands", 0)))
            for attr, key in (("min_table_clearance", "min_table_clearance_m"),
                              ("min_self_distance", "min_self_distance_m"),
                              ("min_obstacle_distance", "min_obstacle_distance_m")):
                v = value.get(key)
                setattr(self, attr, math.inf if v is None else float(v))

    def poll(self, now: float | None = None) -> int:
        """Take the reports that arrived; raises if the monitor's process ended."""
        if self._finished:
            return 0
        lines = self._lines(0.0)
        for kind, value in lines:
            if kind == "eof":
                code = self.proc.poll()
                raise MonitorProcessError(
                    "the bus monitor's process ended unexpectedly"
                    + (f" (exit code {code})" if code is not None else "")
                    + ": the arm is no longer watched")
            self._take(kind, value)
        return len(lines)

    def finish(self, timeout: float = 5.0) -> dict[str, Any] | None:
        """Stop the monitor and read its summary (None if it did not answer in time)."""
        if self._finished:
            return self.summary_data
        self._finished = True
        stdin = self.proc.stdin
        with contextlib.suppress(OSError, ValueError):
            assert stdin is not None
            stdin.write(b"stop\n")
            stdin.flush()
        deadline = time.monotonic() + timeout
        while self.summary_data is None and time.monotonic() < deadline:
            lines = self._lines(max(0.0, deadline - time.monotonic()))
            for kind, value in lines:
                if kind != "eof":
                    self._take(kind, value)
            if any(k == "eof" for k, _ in lines):
                break
        self.close()
        return self.summary_data

    def close(self) -> None:
        self._finished = True
        with contextlib.suppress(OSError, ValueError):
            if self.proc.stdin is not None:
                self.proc.stdin.close()
        try:
            self.proc.wait(2.0)
        except subprocess.TimeoutExpired:
            self.proc.kill()
            self.proc.wait()
        with contextlib.suppress(OSError, ValueError):
            if self.proc.stdout is not None:
                self.proc.stdout.close()


# -- the monitor's side ------------------------------------------------------------------------


class _Report:
    """One JSON line per report on standard output (flushed: the parent polls it)."""

    def __init__(self, stream: Any) -> None:
        self.stream = stream
        self.lock = threading.Lock()
        self.broken = False

    def __call__(self, kind: str, value: Any) -> None:
        with self.lock:
            if self.broken:
                return
            try:
                self.stream.write(json.dumps({kind: value}) + "\n")
                self.stream.flush()
            except (OSError, ValueError):
                self.broken = True  # the parent is gone; stderr still tells the user


def _build(config: MonitorConfig) -> tuple[Any, Any]:
    import can
    import numpy as np

    from hardware.jointmap import JointMap
    from modelctl.model import RobotModel
    from modelctl.monitor.monitor import BusMonitor
    from modelctl.scene.obstacle import Box

    model = RobotModel.from_urdf(config.urdf)
    bus = can.Bus(**config.bus)
    boxes = [Box(name, np.array(pose), np.array(size)) for name, pose, size in config.obstacles]
    jmap = (JointMap(list(config.signs), list(config.offsets or [0.0] * len(config.signs)))
            if config.signs is not None else None)
    monitor = BusMonitor(bus, model, joint_ids=config.joint_ids,
                         table_height=config.table_height, obstacles=boxes, joint_map=jmap,
                         halt_on_violation=config.halt_on_violation)
    # warm up: the first exact judgement builds coal's caches before the first frame
    q = np.clip(np.zeros(model.nv), np.asarray(model.lower), np.asarray(model.upper))
    monitor.judge.judge(q)
    return monitor, bus


def _stand_still(bus: Any, joint_ids: Sequence[int], wait: float) -> str:
    """After a HALT with the loop gone: read every module's position twice, ``STILL_INTERVAL``
    apart, and say whether the arm stands still."""
    import can

    from hardware.powercube import protocol as p

    time.sleep(wait)

    def positions() -> dict[int, float]:
        out: dict[int, float] = {}
        for j in joint_ids:
            arb, data = p.encode_get_param(j, p.Param.ACT_FPOS)
            bus.send(can.Message(arbitration_id=arb, data=data, is_extended_id=False))
        end = time.monotonic() + 0.2
        while len(out) < len(joint_ids) and time.monotonic() < end:
            msg = bus.recv(max(0.0, end - time.monotonic()))
            if msg is None:
                break
            m = msg.arbitration_id - p.ID_ACK
            if m in joint_ids and len(msg.data) >= 6 and msg.data[0] == p.Cmd.GET_PARAM \
                    and msg.data[1] == p.Param.ACT_FPOS:
                out[m] = float(p.decode_get_reply(p.Param.ACT_FPOS, msg.data))
        return out

    first = positions()
    time.sleep(STILL_INTERVAL)
    second = positions()
    missing = [j for j in joint_ids if j not in first or j not in second]
    if missing:
        return f"modules {missing} did not answer; check the arm"
    moved = {j: abs(second[j] - first[j]) for j in joint_ids}
    worst = max(moved, key=moved.__getitem__)
    if moved[worst] <= 1e-6:
        return (f"the arm stands still (every module's position unchanged over "
                f"{STILL_INTERVAL * 1e3:.0f} ms)")
    return (f"module {worst} still moved {moved[worst]:.2e} over {STILL_INTERVAL * 1e3:.0f} ms: "
            "stop the arm by hand")


def serve(config: MonitorConfig, commands: Any, report: _Report) -> int:
    """The monitor's process (see the module docstring)."""
    from hardware.powercube import protocol as p

    signal.signal(signal.SIGINT, signal.SIG_IGN)  # Ctrl-C is the control loop's to handle
    try:
        monitor, bus = _build(config)
    except (ModelctlError, OSError, ValueError) as exc:
        report("error", str(exc))
        return 2
    except Exception as exc:  # the bus: python-can raises its own errors
        report("error", f"{type(exc).__name__}: {exc}")
        return 2
    # real-time priority only after the build and its warm-up: compiling at SCHED_FIFO (a
    # fresh install compiles the monitor's kernels for seconds) would hold a core at a
    # real-time priority, and the kernel's real-time throttling would then stall the
    # loop's threads on that core too
    if config.scheduling is not None:
        from hardware.priority import raise_priority

        raise_priority("monitor", config.scheduling)
    monitor.on_violation = lambda v: report("violation", v.as_dict())
    events = {"stop": threading.Event(), "gone": threading.Event()}

    def read_commands() -> None:
        for line in commands:
            if line.strip() == "stop":
                events["stop"].set()
                return
        events["gone"].set()

    threading.Thread(target=read_commands, name="monitor-commands", daemon=True).start()
    report("ready", os.getpid())
    last_command = math.nan
    # the silence check is armed by the first motion command and disarmed by a HALT: the
    # start-up (resets, parameter reads, recovery waits) and a halted arm are not a hang
    armed = False
    step_time = 0.0
    recv_all = getattr(bus, "recv_all", None)
    put, get, all_ids, set_move, halt_cmd = (p.ID_PUT, p.ID_GET, p.ID_ALL, int(p.Cmd.SET_MOVE),
                                             int(p.Cmd.HALT))
    base_mask = p.ID_BASE_MASK
    while True:
        if events["stop"].is_set():
            report("summary", monitor.summary())
            bus.shutdown()
            return 0
        if events["gone"].is_set():
            break
        try:
            msgs = recv_all(0.005) if recv_all is not None else [bus.recv(0.005)]
        except Exception as exc:  # a failing bus: the monitor can no longer watch
            monitor.halt()
            report("error", f"the monitor's bus failed ({exc}); HALT was sent")
            print(f"modelctl monitor: the bus failed ({exc}); HALT was sent", file=sys.stderr)
            return 1
        now = time.monotonic()
        for msg in msgs:
            if msg is None:
                continue
            monitor.handle(msg)
            arb = msg.arbitration_id
            if msg.is_error_frame or not (arb == all_ids or arb & base_mask in (put, get)):
                continue
            last_command = now
            d = msg.data
            if len(d) >= 1 and d[0] == halt_cmd:
                armed = False
            elif len(d) >= 2 and d[0] == set_move:
                armed = True
                if len(d) >= 8:
                    step_time = max(step_time, int.from_bytes(d[6:8], "little") / 1000.0)
        monitor.watch(time.time())
        if armed and now - last_command > config.silence_timeout:
            armed = False
            monitor.halt()
            text = (f"the control loop sent no command for {config.silence_timeout * 1e3:.0f} "
                    "ms while the arm was commanded (it hangs?): HALT was sent")
            report("silence", text)
            print(f"modelctl monitor: {text}", file=sys.stderr, flush=True)
    # the loop's process is gone without stopping the session
    monitor.halt()
    still = _stand_still(bus, config.joint_ids, step_time)
    text = ("the control loop's process ended without stopping the session; HALT was sent; "
            + still)
    print(f"modelctl monitor: {text}", file=sys.stderr, flush=True)
    summary = {**monitor.summary(), "loop_gone": text}
    if config.report_file is not None:
        with contextlib.suppress(OSError):
            Path(config.report_file).write_text(json.dumps(summary, indent=2) + "\n")
    bus.shutdown()
    return 0


def main() -> int:
    """``python -m modelctl.monitor.process``: configuration on the first stdin line."""
    line = sys.stdin.readline()
    data = json.loads(line)
    data["joint_ids"] = tuple(data["joint_ids"])
    data["obstacles"] = tuple(tuple(o) for o in data["obstacles"])
    config = MonitorConfig(**data)
    return serve(config, sys.stdin, _Report(sys.stdout))


if __name__ == "__main__":
    sys.exit(main())
