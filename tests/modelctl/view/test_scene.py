"""The scene and the replay, without a browser: the guard's picture against an independent
computation, the page's controls (display and replay only), the replay's states."""

from __future__ import annotations

import json
import shutil
from pathlib import Path

import numpy as np
import pinocchio as pin
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from modelctl.config import load_config
from modelctl.model import RobotModel
from modelctl.scene.scene import Scene, scene_path_for
from modelctl.view.record import RunRecord
from modelctl.view.replay import Replay, layout_for_record
from modelctl.view.scene import ArmScene, visual_model_if_different
from modelctl.view.server import start_server, stop_server
from tests.modelctl.conftest import free_port

#: every control the pages may have: display toggles and the replay's own controls
DISPLAY = {("checkbox", "sphere model"), ("checkbox", "ghost arm (command)"),
           ("checkbox", "cutter tip trail"), ("checkbox", "guard lines"),
           ("checkbox", "visual geometry"), ("checkbox", "force feedback arrow")}
REPLAY = {("slider", "time (s)"), ("button", "play"), ("dropdown", "speed"),
          ("button", "previous held / rejected"), ("button", "next held / rejected")}


@pytest.fixture(scope="module")
def replay(short_run: Path, tmp_path_factory: pytest.TempPathFactory):
    run = tmp_path_factory.mktemp("edited") / short_run.name
    shutil.copytree(short_run, run)
    # events as a longer session would have them: a red cut, a knock-over
    events = json.loads((run / "events.json").read_text())
    events += [{"t": 1.0, "event": "cut", "outcome": "red", "station": "flat", "wire": 2,
                "distance": 0.001, "tip": [0, 0, 0]},
               {"t": 1.5, "event": "knocked_over", "station": "vertical"}]
    (run / "events.json").write_text(json.dumps(events))
    # held commands in the log (line i is cycle i - 1)
    lines = (run / "cycles.csv").read_text().splitlines()
    k = lines[0].split(",").index("status")
    for i in (50, 51, 120):
        cells = lines[i].split(",")
        cells[k] = "held_infeasible" if i < 100 else "rejected_table"
        lines[i] = ",".join(cells)
    (run / "cycles.csv").write_text("\n".join(lines) + "\n")
    model = RobotModel.from_urdf(Path("urdf/schunk_5dof.urdf"))
    config = load_config(model.urdf.path)
    scene = Scene.load(scene_path_for(model.urdf.path), 0.0)
    record = RunRecord.load(run)
    server = start_server("127.0.0.1", free_port())
    try:
        arm_scene = ArmScene(server, model, config, scene,
                             layout_for_record(record, model, scene))
        r = Replay(arm_scene, record)
        yield r
        r.close()
    finally:
        stop_server(server)


def test_the_page_has_only_display_and_replay_controls(replay: Replay) -> None:
    controls = set(replay.controls)
    assert controls - DISPLAY - REPLAY == set()
    assert controls >= REPLAY
    # the live page has the display toggles only (the same scene without the replay)
    assert {c for c in replay.scene.controls if c[0] == "checkbox"} <= DISPLAY


def test_the_replay_finds_the_held_commands(replay: Replay) -> None:
    t = replay.record.t
    assert [(a, b, n) for a, b, n in replay.spans] == [
        (t[49], t[50], "held_infeasible"), (t[119], t[119], "rejected_table")]
    replay.slider.value = 0.0
    assert replay.jump(+1) == t[49]
    assert replay.record.status[replay.index] != replay.record.status[0]
    assert replay.jump(+1) == t[119]
    assert replay.jump(+1) is None
    assert replay.jump(-1) == t[49]


def test_the_replay_state_follows_the_log_and_the_events(replay: Replay) -> None:
    r = replay.record
    for k in (0, 99, 150, r.cycles - 1):
        s = replay.fill(k)
        np.testing.assert_array_equal(s.q_meas, r.group("measured_q")[k])
        np.testing.assert_array_equal(s.tip, r.tip[k])
        flat_red = 2                                      # station "flat" comes first
        assert s.cut[flat_red] == (1.0 if r.t[k] >= 1.0 else 0.0)
        assert s.cut.sum() == s.cut[flat_red]
        assert s.standing.tolist() == [1.0, 1.0, 0.0 if r.t[k] >= 1.5 else 1.0]
        expect = (r.group("smoothed_q")[k] if r.data["engaged"][k] > 0.5
                  else r.group("sent_q")[k])
        np.testing.assert_array_equal(s.q_ghost, expect)
    assert replay.show(1.2) == r.index_at(1.2)


def test_the_replay_draws_the_force_feedback_at_the_tip(replay: Replay) -> None:
    r = replay.record
    push = r.push
    felt = np.flatnonzero(np.linalg.norm(push, axis=1) > 0)
    assert len(felt) > 5                        # the fixture near 1.6 s
    k = int(felt[len(felt) // 2])
    s = replay.fill(k)
    np.testing.assert_array_equal(s.push, push[k])
    replay.show(float(r.t[k]))
    scene = replay.scene
    assert scene.force_arrow.visible and scene.force_label.visible
    assert scene.force_label.text == f"{np.linalg.norm(push[k]):.2f} N"
    assert "force feedback" in scene.readout.content
    quiet = int(np.flatnonzero(np.linalg.norm(push, axis=1) == 0)[0])
    replay.show(float(r.t[quiet]))
    assert not scene.force_arrow.visible


def _independent_picture(model: RobotModel, scene: ArmScene, q: np.ndarray
                         ) -> tuple[float, float]:
    """Nearest pair gap and table clearance from Pinocchio's joint placements and the
    sphere table, by brute force."""
    data = model.pin.createData()
    pin.forwardKinematics(model.pin, data, model.to_pinocchio(q, np.zeros(model.pin.nq)))
    pin.updateFramePlacements(model.pin, data)
    sp = scene.spheres
    centres = np.array([data.oMi[int(j)].act(np.asarray(c)) for j, c in
                        zip(sp.joints, sp.local, strict=True)])
    gaps = [np.linalg.norm(centres[i] - centres[j]) - sp.radii[i] - sp.radii[j]
            for i, j in zip(sp.pair_i, sp.pair_j, strict=True)]
    low = [c[2] - r for c, r, j in zip(centres, sp.radii, sp.joints, strict=True) if j != 0]
    low += [data.oMf[model.frame_id(n)].translation[2] for n in ("tcp", "cutter_tip")]
    return float(min(gaps)), float(min(low))


@settings(max_examples=40)
@given(st.lists(st.floats(-1.0, 1.0), min_size=5, max_size=5))
def test_the_guard_picture_matches_an_independent_computation(replay: Replay,
                                                              u: list[float]) -> None:
    scene = replay.scene
    model = scene.model
    q = np.asarray(model.lower) + (np.asarray(u) + 1.0) / 2.0 * (
        np.asarray(model.upper) - np.asarray(model.lower))
    picture = scene.guard_picture(q)
    gap, low = _independent_picture(model, scene, q)
    assert picture["pair"]["distance"] == pytest.approx(gap, abs=1e-9)
    assert picture["table"]["distance"] == pytest.approx(low, abs=1e-9)
    pa, pb = picture["pair"]["pa"], picture["pair"]["pb"]
    assert np.linalg.norm(pb - pa) == pytest.approx(abs(gap), abs=1e-9)


def test_the_visual_geometry_is_drawn_only_where_it_differs(tmp_path: Path) -> None:
    src = Path("urdf/schunk_5dof.urdf")
    model = RobotModel.from_urdf(src)
    visual, note = visual_model_if_different(model)
    assert len(visual.geometryObjects) == 0 and "= collision" in note
    # a URDF whose gripper looks different from its collision box
    text = src.read_text()
    a = text.index('<visual name="gripper_body">')
    b = text.index("</visual>", a)
    changed = text[:a] + text[a:b].replace('box size="0.080 0.114 0.082"',
                                           'box size="0.070 0.100 0.070"') + text[b:]
    for f in src.parent.glob("schunk_5dof*.toml"):
        shutil.copy(f, tmp_path / f.name)
    (tmp_path / "schunk_5dof.urdf").write_text(changed)
    visual, note = visual_model_if_different(RobotModel.from_urdf(tmp_path / "schunk_5dof.urdf"))
    assert len(visual.geometryObjects) == 12 and "differs" in note
