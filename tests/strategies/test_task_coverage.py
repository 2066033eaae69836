"""End to end without clutching: the Omni moved from an engage pose to the posture of a
wire station drives the arm there through PPC, the smoothing and the guard."""

from __future__ import annotations

import math

import numpy as np
import pytest

from modelctl.config import load_config
from modelctl.model import forward, frame_position
from modelctl.safety.guard import SafetyGuard
from modelctl.smoothing import EWMA, THESIS_ALPHA
from strategies.registry import create

DT = 0.01


def _station(r, h, d1=0.268, l1=0.360, l2=0.4443):
    x, z = r, h - d1
    e4 = -math.acos((x * x + z * z - l1 * l1 - l2 * l2) / (2 * l1 * l2))
    e2 = math.atan2(z, x) - math.atan2(l2 * math.sin(e4), l1 + l2 * math.cos(e4))
    return -e2, -e4                                   # q2, q4 (q3 = 0, elbow up)


def _omni_for(q1, q2, q4, k1=1.5):
    """The Omni pose that eq. 6.2 with the default gains maps onto (q1, q2, 0, q4)."""
    t2 = -q2
    return np.array([q1 / k1, t2, t2 + math.pi / 2 - q4, 0.0, 0.0, 0.0])


@pytest.mark.parametrize("r, h, base", [(0.5, 0.06, 1.0), (0.6, 0.03, -1.0), (0.45, 0.12, 0.0)])
def test_a_station_is_reached_without_a_clutch(arm, make_master, make_slave, r, h, base):
    guard = SafetyGuard.from_config(arm, load_config(arm.urdf.path))
    strategy = create("ppc", arm, {}, "t.toml")
    smooth = EWMA(THESIS_ALPHA)
    home = np.array([0.0, -0.6, 0.0, 1.6, 0.0])
    th0 = _omni_for(*home[[0, 1, 3]])
    q2, q4 = _station(r, h)
    th1 = _omni_for(base, q2, q4)
    # both Omni poses lie inside its ranges (device-facts §6.4): no clutch needed
    for th in (th0, th1):
        assert abs(th[0]) <= 0.96 and 0.0 <= th[1] <= 1.745
        assert -0.785 <= th[2] - th[1] <= 1.222
    sl = make_slave(arm, home)
    strategy.engage(make_master(th0), sl)
    smooth.reset(home)
    statuses = set()
    for k in range(900):              # 5 s move (peak 0.31 rad/s at the base), 4 s hold
        s = min(1.0, k / 500)
        th = th0 + (th1 - th0) * (0.5 - 0.5 * math.cos(math.pi * s))
        q_cmd = smooth.step(strategy.command(make_master(th, t=k * DT), sl, DT))
        q_send, verdict = guard.filter(sl.q_sent, q_cmd, DT)
        statuses.add(verdict.status.value)
        sl.q_sent[:] = q_send
        sl.q[:] = q_send
    assert statuses == {"accepted"}
    ws = arm.workspace()
    forward(arm, ws, sl.q_sent)
    tip = frame_position(arm, ws, arm.frame_id("cutter_tip"))
    want = np.array([r * math.cos(base), r * math.sin(base), h])
    assert np.linalg.norm(tip - want) < 0.003
