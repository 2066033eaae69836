"""``modelctl monitor``: the stand-alone bus monitor at the terminal."""

from __future__ import annotations

import json
import os
import subprocess
import sys
import threading

import can
import pytest

from hardware.powercube import protocol as p
from modelctl.cli import main


def _traffic(channel: str, stop: threading.Event, q: list[float]) -> None:
    """Send one cycle every 50 ms until ``stop`` (the monitor opens its bus at some point)."""
    with can.Bus(interface="virtual", channel=channel) as bus:
        while not stop.wait(0.05):
            for j, v in enumerate(q, start=1):
                arb, data = p.encode_move_step(j, v, 0.5, extended=True)
                bus.send(can.Message(arbitration_id=arb, data=data, is_extended_id=False))
            arb, data = p.encode_start_motion_all()
            bus.send(can.Message(arbitration_id=arb, data=data, is_extended_id=False))


def _run_with(channel: str, q: list[float], args: list[str], capsys) -> tuple[int, str]:
    stop = threading.Event()
    sender = threading.Thread(target=_traffic, args=(channel, stop, q))
    sender.start()
    try:
        code = main(["monitor", "--interface", "virtual", "--channel", channel, *args])
    finally:
        stop.set()
        sender.join()
    return code, capsys.readouterr().out


def test_a_dive_into_the_table_is_reported(capsys):
    channel = f"cli-monitor-{os.getpid()}-dive"
    code, out = _run_with(channel, [0.0, 1.0, 0.8, 0.5, 0.0], ["--duration", "1.0"], capsys)
    assert code == 1
    lines = out.splitlines()
    assert lines[0].startswith("monitoring virtual")
    assert any(line.startswith("UNSAFE") and "~ table: penetrates" in line for line in lines)
    assert "unsafe 1, halts sent 1" in out


def test_safe_traffic_json_summary(capsys):
    channel = f"cli-monitor-{os.getpid()}-safe"
    code, out = _run_with(channel, [0.0, -0.5, 0.5, 0.5, 0.0],
                          ["--duration", "1.0", "--json", "--no-halt"], capsys)
    assert code == 0
    s = json.loads(out)
    assert s["frames"] >= 6 and s["commands_judged"] >= 1
    assert s["unsafe_commands"] == 0
    assert s["min_table_clearance_m"] > 0.1 and s["halts_sent"] == 0


@pytest.mark.parametrize("args, fragment", [
    (["--interface", "nonsense", "--channel", "x"], "no interface 'nonsense'"),
    (["--interface", "virtual", "--channel", "x", "--joint-ids", "1", "2"],
     "gives 2 module ids"),
    (["--interface", "virtual", "--channel", "x", "--bitrate", "300"], "--bitrate 300"),
    (["--interface", "virtual", "--channel", "x", "--duration", "-1"], "--duration"),
])
def test_bad_input_exits_2_with_one_line(args, fragment):
    res = subprocess.run([sys.executable, "-m", "modelctl", "monitor", *args],
                         capture_output=True, text=True, timeout=60)
    assert res.returncode == 2, res
    assert len(res.stderr.strip().splitlines()) == 1 and fragment in res.stderr
