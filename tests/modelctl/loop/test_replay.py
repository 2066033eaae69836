"""Replayed master trajectories that would hurt the arm: a dive into the table, folding the
arm onto its base, and jumps. The guard holds or projects them; the bus monitor (exact
geometry, no spheres) counts 0 unsafe commands, with the QP off and on."""

from __future__ import annotations

import numpy as np
import pytest

from hardware.masters.replay import write_replay_csv
from modelctl.loop.session import SessionOptions, build_session
from modelctl.seams import DEADMAN

HOME = np.array([0.0, 0.2618, -0.3665, 0.0, 0.7854, 0.0])


def trajectory(path, kind):
    rows = []
    t = np.arange(0.0, 9.0, 0.01)
    for ti in t:
        theta = HOME.copy()
        w = float(np.clip((ti - 1.0) / 5.0, 0.0, 1.0))
        if kind == "dive":                 # stylus from high up down to its stop
            sh = 1.7 - 1.7 * w
            theta[1], theta[2] = sh, sh + 0.2
        elif kind == "fold":               # the arm pitches down onto its base column
            sh, rel = 0.9 - 0.9 * w, -0.78 + 1.98 * w  # (wrist up, so the table is not first)
            theta[1], theta[2] = sh, sh + rel
        elif kind == "jump":               # the stylus jumps back and forth
            theta[1], theta[2] = 0.9, 0.9 - 0.3
            if 2.0 <= ti < 4.0 or 5.0 <= ti < 6.0:
                theta[0] += 0.9
                theta[1] -= 0.8
                theta[2] -= 1.5
        buttons = DEADMAN if ti >= 0.5 else 0
        rows.append((ti, theta, buttons))
    write_replay_csv(path, rows)
    return path


@pytest.mark.parametrize("qp", [False, True])
@pytest.mark.parametrize("kind", ["dive", "fold", "jump"])
def test_a_harmful_replay_is_held_or_projected_and_nothing_unsafe_is_sent(tmp_path, kind, qp):
    path = trajectory(tmp_path / f"{kind}.csv", kind)
    # the dive without the stations (they would stop the arm first), so the table does
    with build_session(SessionOptions(master=f"replay:{path}", qp=qp, run_dir=None,
                                      no_scene=kind == "dive")) as s:
        summary = s.run()
    assert summary["halt"] is None, summary["halt"]
    assert summary["end"] == "master_ended"
    assert summary["unsafe_commands"] == 0
    counts = summary["status_counts"]
    intervened = sum(v for k, v in counts.items() if k.startswith(("rejected", "held",
                                                                  "projected")))
    if kind != "jump":
        assert intervened > 0, counts        # the guard had to step in
        rule = {"dive": "table", "fold": "self_collision"}[kind]
        assert summary["min_guard_margin"][rule] < 0.01
    # what was sent kept every margin, whatever was refused
    assert all(m is None or m >= 0 for m in summary["min_sent_margin"].values()), \
        summary["min_sent_margin"]
    if qp:
        assert not any(k.startswith("held") for k in counts), counts
    assert summary["min_table_clearance_m"] > 0
