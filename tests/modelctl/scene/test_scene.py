"""The scene file, the stations' geometry and the task's bookkeeping (thesis §9.1)."""

from __future__ import annotations

import math

import numpy as np
import pytest

from modelctl.errors import ConfigError
from modelctl.resources import ARM_URDF, shipped_urdf
from modelctl.scene.scene import Scene, scene_path_for
from modelctl.scene.station import Station, StationSpec
from modelctl.scene.task import TaskState


def corners(box):
    out = []
    for sx in (-1, 1):
        for sy in (-1, 1):
            for sz in (-1, 1):
                out.append(box.pose[:3, 3] + box.pose[:3, :3] @ (np.array([sx, sy, sz]) * box.half))
    return np.array(out)


@pytest.mark.parametrize("tilt", [0.0, math.pi / 4, math.pi / 2])
def test_a_station_stands_on_the_table_and_its_wires_face_the_arm(tilt):
    st = Station.build(StationSpec("s", distance=0.6, azimuth=0.3, tilt=tilt), table_height=0.02)
    lowest = min(corners(b)[:, 2].min() for b in st.boxes)
    assert lowest == pytest.approx(0.02, abs=1e-12)
    radial = np.array([math.cos(0.3), math.sin(0.3), 0.0])
    # the normal leans from up (flat) to toward the arm (vertical)
    assert st.normal @ np.array([0, 0, 1.0]) == pytest.approx(math.cos(tilt), abs=1e-12)
    assert st.normal @ -radial == pytest.approx(math.sin(tilt), abs=1e-12)
    plate = st.boxes[0]
    top = plate.pose[:3, 3] + plate.pose[:3, :3] @ np.array([0, 0, plate.half[2]])
    for w in st.wires:
        # every wire runs 4 cm in front of the plate's top face, between the clamps
        assert (w.midpoint - top) @ st.normal == pytest.approx(0.04, abs=1e-12)
        assert np.all(plate.signed_distance(np.array([w.a, w.b, w.midpoint])) > 0.039)
    assert sum(w.red for w in st.wires) == 1
    assert st.knockable == (tilt > 0)


def test_the_shipped_scene_loads():
    urdf = shipped_urdf(ARM_URDF)
    scene = Scene.load(scene_path_for(urdf), 0.0)
    assert [s.name for s in scene.stations] == ["flat", "angled", "vertical"]
    assert len(scene.obstacles) == 9
    assert scene.cut_tolerance < 0.015


@pytest.mark.parametrize(("text", "needle"), [
    ("[task]\ncut_tolerance = 0.02\n[[station]]\nname='a'\ndistance=0.5\nazimuth=0\n",
     "half the wire spacing"),
    ("[[station]]\nname='a'\ndistance=0.5\nazimuth=0\nred=7\n", "red = 7"),
    ("[[station]]\nname='a'\ndistance=0.5\nazimuth=0\ncolour='red'\n", "unknown key"),
    ("[[station]]\nname='a'\ndistance=-1\nazimuth=0\n", "positive"),
    ("[[station]]\nname='a'\ndistance=0.5\nazimuth=0\ntilt=2.0\n", "tilt"),
    ("[stations]\n", "unknown section"),
    ("[[station]]\nname='a'\ndistance=0.5\nazimuth=0\n[[station]]\nname='a'\ndistance=0.6\n"
     "azimuth=1\n", "unique"),
    ("[[station\n", "not valid TOML"),
])
def test_bad_scene_files_are_one_line_errors(tmp_path, text, needle):
    path = tmp_path / "arm.scene.toml"
    path.write_text(text)
    with pytest.raises(ConfigError) as exc:
        Scene.load(path, 0.0)
    assert needle in str(exc.value)
    assert "\n" not in str(exc.value)


def test_a_missing_scene_file_names_the_fix(tmp_path):
    with pytest.raises(ConfigError, match="--scene"):
        Scene.load(tmp_path / "none.scene.toml", 0.0)


def _task():
    specs = [StationSpec("a", 0.5, 0.5), StationSpec("b", 0.6, 0.0, tilt=math.pi / 4),
             StationSpec("c", 0.7, -0.5, tilt=math.pi / 2)]
    return TaskState(Scene(None, tuple(Station.build(s, 0.0) for s in specs), 0.012))


def test_a_cut_takes_the_nearest_wire_within_the_tolerance():
    task = _task()
    a = task.scene.stations[0]
    black = next(w for w in a.wires if not w.red)
    ev = task.cut(1.0, black.midpoint + np.array([0, 0, 0.011]))
    assert ev.outcome == "black" and task.wrong_wires_cut == 1 and task.wires_cut == 0
    # the same wire cannot be cut twice; far from every wire is a miss
    assert task.cut(1.5, black.midpoint).outcome != "black" or task.wrong_wires_cut == 1
    assert task.cut(2.0, np.array([0.0, 0.0, 1.0])).outcome == "missed"
    ev = task.cut(3.0, a.red_wire.a + 0.3 * (a.red_wire.b - a.red_wire.a))
    assert ev.outcome == "red" and task.progress[0].red_cut and task.current == 1


def test_cutting_at_a_later_station_forfeits_the_ones_before():
    task = _task()
    c = task.scene.stations[2]
    assert task.cut(1.0, c.red_wire.midpoint).outcome == "red"
    assert [p.lost for p in task.progress] == ["forfeited", "forfeited", None]
    assert task.finished and task.wires_cut == 1 and task.stations_lost == 2


def test_only_tilted_stations_are_knocked_over_and_they_stay_lost():
    task = _task()
    task.knock_over(0)                       # the flat one lies flush: nothing happens
    assert task.standing[0] and task.progress[0].lost is None
    task.knock_over(1)
    assert not task.standing[1] and task.progress[1].lost == "knocked"
    # its wires cannot be cut any more
    ev = task.cut(1.0, task.scene.stations[1].red_wire.midpoint)
    assert ev.outcome == "missed"
    assert task.summary()["stations"]["b"]["lost"] == "knocked"
