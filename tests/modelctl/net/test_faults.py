"""Faults between the stations (a shim on the operator's side), end to end on loopback
against the simulated arm: each ends as specified (carry on, hold, or halt with its
reason) and the bus monitor counts 0 unsafe commands."""

from __future__ import annotations

import csv
from pathlib import Path
from typing import Any

import numpy as np
import pytest

from modelctl.net.faults import FaultPlan
from modelctl.net.settings import NetSettings

from .conftest import arm_session, free_port, operator_thread, tcp_link

pytestmark = pytest.mark.filterwarnings("ignore::DeprecationWarning")


def _run(tmp_path: Path, replay: Path, plan: FaultPlan | None, duration: float = 3.0,
         net: NetSettings | None = None) -> tuple[dict[str, Any], Any]:
    port = free_port()
    session = arm_session(tcp_link(port, True), tmp_path, net=net, duration=duration)
    try:
        with operator_thread(tcp_link(port, False), replay, plan) as station:
            summary = session.run()
    finally:
        session.close()
    return summary, station


def _safe(s: dict[str, Any]) -> None:
    assert s["unsafe_commands"] == 0
    assert s["commands_judged_by_monitor"] > 0


def _carried_on(s: dict[str, Any]) -> None:
    _safe(s)
    assert s["halt"] is None and s["end"] == "duration"
    judged = sum(v for k, v in s["status_counts"].items() if k != "released")
    # after the clock exchange and the replay's deadman press, the arm follows
    assert judged > 0.5 * s["cycles"], s["status_counts"]


def _sent(tmp_path: Path) -> np.ndarray:
    with open(tmp_path / "arm" / "cycles.csv") as f:
        rows = list(csv.DictReader(f))
    return np.array([[float(r[f"sent_q{i}"]) for i in range(1, 6)] for r in rows])


def test_clean_link_follows(tmp_path: Path, replay_file: Path) -> None:
    s, st = _run(tmp_path, replay_file, None)
    _carried_on(s)
    n = s["net"]
    assert n["dropped"] == 0 and n["refused"] == 0
    assert n["clock_offset_ms"] is not None and abs(n["clock_offset_ms"]) < 20.0
    assert n["delay"]["median_ms"] < 20.0
    assert np.ptp(_sent(tmp_path)[:, 0]) > 0.02          # the waist followed the sweep
    assert st.states > 0 and st.state is not None         # the state came back


def test_delay_50ms_carries_on(tmp_path: Path, replay_file: Path) -> None:
    s, _ = _run(tmp_path, replay_file, FaultPlan(delay=0.05))
    _carried_on(s)
    assert 40.0 < s["net"]["delay"]["median_ms"] < 80.0


def test_delay_200ms_holds(tmp_path: Path, replay_file: Path) -> None:
    s, _ = _run(tmp_path, replay_file, FaultPlan(delay=0.2))
    _safe(s)
    assert s["halt"] is None and s["end"] == "duration"
    assert set(s["status_counts"]) == {"released"}          # held all along
    assert 170.0 < s["net"]["delay"]["median_ms"] < 260.0
    assert np.ptp(_sent(tmp_path), axis=0).max() == 0.0     # not moved at all


def test_jitter_carries_on_and_drops_the_overtaken(tmp_path: Path, replay_file: Path) -> None:
    s, _ = _run(tmp_path, replay_file, FaultPlan(delay=0.04, jitter=0.02, seed=3))
    _carried_on(s)
    n = s["net"]
    assert n["dropped"] > 0                               # reordered by the jitter
    assert n["delay"]["jitter_ms"] > 2.0


def test_loss_10_percent_carries_on(tmp_path: Path, replay_file: Path) -> None:
    s, st = _run(tmp_path, replay_file, FaultPlan(loss=0.1, seed=4))
    _carried_on(s)
    f = st.out.counts()
    assert f["lost"] > 0.05 * st.seq
    assert s["net"]["received"] <= st.seq - f["lost"] + 1


def test_duplicates_and_reordering_are_dropped(tmp_path: Path, replay_file: Path) -> None:
    s, st = _run(tmp_path, replay_file, FaultPlan(duplicate=0.2, reorder=0.2, seed=5))
    _carried_on(s)
    f = st.out.counts()
    assert f["duplicated"] > 0 and f["reordered"] > 0
    assert s["net"]["dropped"] >= 0.5 * f["duplicated"]


def test_cut_link_halts_with_its_reason(tmp_path: Path, replay_file: Path) -> None:
    net = NetSettings(hold_timeout=0.1, halt_timeout=0.5)
    s, _ = _run(tmp_path, replay_file, FaultPlan(cut_at=1.2, cut_for=30.0), duration=6.0,
                net=net)
    _safe(s)
    assert s["end"] == "link_down"
    assert s["halt"]["cause"] == "link_down" and "link is down" in s["halt"]["message"]
    assert s["net"]["holds"] >= 1                          # held before it halted


def test_short_cut_holds_then_reengages_without_a_jump(tmp_path: Path,
                                                       replay_file: Path) -> None:
    s, _ = _run(tmp_path, replay_file, FaultPlan(cut_at=0.9, cut_for=0.4), duration=2.5)
    _carried_on(s)
    assert s["net"]["holds"] >= 1 and s["net"]["hold_s"] >= 0.3
    with open(tmp_path / "arm" / "cycles.csv") as f:
        rows = list(csv.DictReader(f))
    engaged = np.array([float(r["engaged"]) for r in rows])
    starts = np.flatnonzero(np.diff(engaged) > 0) + 1
    assert len(starts) >= 2                                # engaged again after the hold
    k = starts[-1]
    strat = np.array([float(rows[k][f"strategy_q{i}"]) for i in range(1, 6)])
    held = np.array([float(rows[k - 1][f"sent_q{i}"]) for i in range(1, 6)])
    # the clutch: the strategy starts from where the arm holds, whatever the master did
    assert np.abs(strat - held).max() < 1e-9
