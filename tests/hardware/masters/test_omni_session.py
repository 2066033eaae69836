"""A whole teleoperation session with force feedback on the Omni (over the fake
``pyOpenHaptics``), on the real clock: the hand of a recorded scripted session is replayed
through the device, the deadman is let go while a fixture pushes, then the device fails.
Every ``HD_CURRENT_FORCE`` written is checked: never above the clamp, never a step, zero in
the very tick the deadman is seen released, zero from the tick the device fails, zero last.
"""

from __future__ import annotations

import sys
import time

import numpy as np
import pytest

from modelctl.loop.session import SessionOptions, build_session
from modelctl.seams import DEADMAN
from tests.hardware.masters.fake_openhaptics import FakeDevice, make_fake

RECORD_S = 9.0
#: the deadman is let go in this window (s since the device opened), then held again
RELEASE = (4.3, 4.7)
#: the device fails (get_joints raises) from this time on
FAIL_AT = 7.9


@pytest.fixture(scope="module")
def recorded(tmp_path_factory) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """The master's stream of a scripted session in simulated time: t, six angles, buttons."""
    d = tmp_path_factory.mktemp("recorded")
    with build_session(SessionOptions(run_dir=d, run_name="rec", duration=RECORD_S)) as s:
        s.run()
    data = np.genfromtxt(d / "rec" / "cycles.csv", delimiter=",", names=True, dtype=None,
                         encoding="utf-8")
    angles = np.stack([data[f"master_j{k}"] for k in range(1, 7)], axis=1)
    return data["t"] - data["t"][0], angles, data["buttons"].astype(int)


@pytest.fixture
def dev(monkeypatch, recorded):
    t_rec, angles, buttons = recorded
    d = FakeDevice()
    d.period = 0.001                    # the Omni's 1 kHz servo
    d.seen: dict[int, int] = {}         # tick -> the buttons the device reported in it
    d.t0 = None                         # time.monotonic() of the loop's first cycle

    def stream(_: float) -> tuple[list[float], int]:
        # the recording starts with the loop (until then: its first sample, released)
        t = 0.0 if d.t0 is None else time.monotonic() - d.t0
        k = min(int(np.searchsorted(t_rec, t)), len(t_rec) - 1)
        b = int(buttons[k])
        if RELEASE[0] <= t < RELEASE[1]:
            b &= ~DEADMAN
        if t >= FAIL_AT and d.fail_after is None:
            d.fail_after = d.tick - 1
        d.seen[d.tick] = b
        return angles[k].tolist(), b

    d.stream = stream
    for name, module in make_fake(d).items():
        monkeypatch.setitem(sys.modules, name, module)
    yield d
    if getattr(d, "stop", None) is not None:
        d.stop.set()
        d.thread.join(timeout=2.0)


def _timing(summary: dict) -> str:
    """What a real-clock session that halted early says of its scheduling and timing."""
    keys = ("scheduling", "deadline_misses", "cycle_us", "cycle_critical_us",
            "period_jitter_us", "halt")
    return "; ".join(f"{k} {summary.get(k)}" for k in keys)


def test_every_force_written_in_a_replayed_session_is_safe(dev, tmp_path, capfd) -> None:
    opts = SessionOptions(master="omni", feedback=True, duration=RECORD_S + 2.0,
                          run_dir=tmp_path, run_name="omni")
    with build_session(opts) as s:
        def started(_loop) -> None:
            if dev.t0 is None:
                dev.t0 = time.monotonic()

        s.loop.p.watchers = (*s.loop.p.watchers, started)
        summary = s.run()
        limits = s.loop.p.master.force.limits
    assert summary["setup"]["feedback"] == "on"
    # the device's failure halts the arm at once, named as the master's (the bus monitor,
    # in its own process, never saw the loop fall silent while the arm was commanded)
    assert summary["halt"]["cause"] == "master_error", _timing(summary)
    assert summary["halt"]["message"].startswith("master: Phantom Omni")
    assert "sent no command" not in capfd.readouterr().err

    f = np.array(dev.forces)
    ticks = np.array(dev.force_ticks)
    times = np.array(dev.force_times)
    norm = np.linalg.norm(f, axis=1)
    pushed = norm > 0
    # the fixtures pushed, and before the release too
    assert pushed.sum() > 200
    assert pushed[times - dev.t0 < RELEASE[0]].any()
    # the clamp, keeping the direction
    assert norm.max() <= limits.max_force + 1e-12
    # no step: a change between two writes is at most max_rate × the time between their
    # readings (+ 1 ms for where in the tick the servo read its clock); a drop to zero may
    # be immediate
    change = np.linalg.norm(np.diff(f, axis=0), axis=1)
    allowed = limits.max_rate * (np.diff(times) + 1e-3)
    to_zero = norm[1:] == 0
    assert (change[~to_zero] <= allowed[~to_zero]).all()
    # released: zero in the very tick the device reported the deadman up
    released = np.array([not dev.seen.get(int(k), DEADMAN) & DEADMAN for k in ticks])
    assert released.sum() > 100
    assert (norm[released] == 0).all()
    # the device failed: zero from that tick on, and the last force written is zero
    assert dev.fail_after is not None
    assert (norm[ticks > dev.fail_after] == 0).all()
    assert dev.forces[-1] == (0.0, 0.0, 0.0)
    # the run log has what the device layer rendered, within the same clamp
    data = np.genfromtxt(tmp_path / "omni" / "cycles.csv", delimiter=",", names=True,
                         dtype=None, encoding="utf-8")
    logged = np.linalg.norm(np.stack([data["force_x"], data["force_y"], data["force_z"]],
                                     axis=1), axis=1)
    assert logged.max() <= limits.max_force + 1e-6 and (logged > 0).sum() > 20
