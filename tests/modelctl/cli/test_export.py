"""``modelctl export RUN_DIR --mcap``: the MCAP file reads back with the mcap reader, every
channel; per-cycle channels carry one message per cycle, equal to the CSV."""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np
import pinocchio as pin
import pytest

from modelctl.cli import main
from modelctl.export.mcap import PER_CYCLE, start_time_ns
from modelctl.model import RobotModel
from modelctl.view.record import RunRecord


def _messages(path: Path) -> dict[str, list[tuple[object, object, dict]]]:
    from mcap.reader import make_reader

    out: dict[str, list] = {}
    with path.open("rb") as fh:
        reader = make_reader(fh)
        summary = reader.get_summary()
        assert summary is not None and summary.statistics is not None
        for schema, channel, message in reader.iter_messages():
            assert schema is not None and schema.encoding == "jsonschema"
            assert channel.message_encoding == "json"
            out.setdefault(channel.topic, []).append((schema, message,
                                                      json.loads(message.data)))
        stats = summary.statistics
        assert stats.message_count == sum(len(v) for v in out.values())
    return out


@pytest.fixture(scope="module")
def exported(short_run: Path, tmp_path_factory: pytest.TempPathFactory) -> tuple[Path, dict]:
    out = tmp_path_factory.mktemp("mcap") / "run.mcap"
    assert main(["export", str(short_run), "--mcap", "--out", str(out)]) == 0
    return out, _messages(out)


def test_every_channel_reads_back_with_one_message_per_cycle(short_run: Path,
                                                              exported: tuple[Path, dict]
                                                              ) -> None:
    _, msgs = exported
    record = RunRecord.load(short_run)
    summary = json.loads((short_run / "summary.json").read_text())
    assert record.cycles == summary["cycles"]
    assert set(msgs) == {*PER_CYCLE, "/events"}
    for topic in PER_CYCLE:
        assert len(msgs[topic]) == summary["cycles"], topic
    events = json.loads((short_run / "events.json").read_text())
    assert [m for _, _, m in msgs.get("/events", [])] == events
    # the values are the CSV's
    t0 = start_time_ns(short_run)
    assert t0 == 1797314400 * 10**9                   # 2026-12-15 06:00:00 UTC in the name
    meas = record.group("measured_q")
    for k in (0, record.cycles // 2, record.cycles - 1):
        _, message, joints = msgs["/joints"][k]
        assert message.log_time == t0 + round(record.t[k] * 1e9)
        assert joints["measured"] == meas[k].tolist()
        assert len(set(joints["names"])) == meas.shape[1]
        verdict = msgs["/verdict"][k][2]
        assert verdict["engaged"] == bool(record.data["engaged"][k])
        margins = msgs["/margins"][k][2]
        assert set(margins) == {"t", *record.rule_names}
        tip = msgs["/tip"][k][2]
        assert [tip["x"], tip["y"], tip["z"]] == record.tip[k].tolist()


def test_the_transforms_are_the_links_poses(short_run: Path, exported: tuple[Path, dict],
                                            arm: RobotModel) -> None:
    _, msgs = exported
    record = RunRecord.load(short_run)
    schema = msgs["/tf"][0][0]
    assert schema.name == "foxglove.FrameTransforms"
    data = arm.pin.createData()
    k = record.cycles - 1
    q = record.group("measured_q")[k]
    pin.framesForwardKinematics(arm.pin, data, q)
    tfs = {tf["child_frame_id"]: tf for tf in msgs["/tf"][k][2]["transforms"]}
    assert set(tfs) >= set(arm.urdf.links)
    for link in arm.urdf.links:
        M = data.oMf[arm.pin.getFrameId(link)]
        tf = tfs[link]
        assert tf["parent_frame_id"] == "world"
        p = tf["translation"]
        np.testing.assert_allclose([p["x"], p["y"], p["z"]], M.translation, atol=1e-12)
        r = tf["rotation"]
        R = pin.Quaternion(r["w"], r["x"], r["y"], r["z"]).toRotationMatrix()
        np.testing.assert_allclose(R, M.rotation, atol=1e-12)


def test_export_refuses_bad_input(tmp_path: Path, short_run: Path,
                                  capsys: pytest.CaptureFixture[str]) -> None:
    assert main(["export", str(tmp_path / "nope"), "--mcap"]) == 2
    err = capsys.readouterr().err
    assert "no such run folder" in err and len(err.strip().splitlines()) == 1
    assert main(["export", str(tmp_path), "--mcap"]) == 2
    assert "has no cycles.csv" in capsys.readouterr().err
    assert main(["export", str(short_run), "--mcap", "--out", str(tmp_path / "x.csv")]) == 2
    assert "ending in .mcap" in capsys.readouterr().err
    assert not (tmp_path / "x.csv").exists()
    with pytest.raises(SystemExit) as exc:
        main(["export", str(short_run)])                  # the format is required
    assert exc.value.code == 2
