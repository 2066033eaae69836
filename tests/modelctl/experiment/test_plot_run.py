"""``modelctl plot RUN_DIR``: the PNG files of a short run, each showing data."""

from __future__ import annotations

import json

import numpy as np
import pytest
from matplotlib import image

from modelctl.cli import main
from modelctl.errors import InputError
from modelctl.experiment.plots import plot_any
from modelctl.experiment.plots.run import OUTPUTS, lane_of, load_run, sent_margins

PNG_SIGNATURE = b"\x89PNG\r\n\x1a\n"


@pytest.fixture(scope="module")
def run_dir(tmp_path_factory):
    runs = tmp_path_factory.mktemp("runs")
    code = main(["teleop", "--strategy", "bpsc", "--duration", "6", "--runs", str(runs),
                 "--quiet"])
    assert code == 0
    (folder,) = runs.iterdir()
    return folder


def _coloured_fraction(png):
    pixels = image.imread(png)[..., :3]
    background = pixels[0, 0]
    return float(np.mean(np.any(np.abs(pixels - background) > 0.05, axis=-1)))


def _share_of(png, hex_colour, tol=0.02):
    pixels = image.imread(png)[..., :3]
    rgb = np.array([int(hex_colour[i:i + 2], 16) / 255 for i in (1, 3, 5)])
    return float(np.mean(np.all(np.abs(pixels - rgb) < tol, axis=-1)))


@pytest.fixture(scope="module")
def feedback_dir(tmp_path_factory):
    runs = tmp_path_factory.mktemp("feedback")
    assert main(["teleop", "--feedback", "--duration", "5", "--runs", str(runs),
                 "--quiet"]) == 0
    (folder,) = runs.iterdir()
    return folder


def test_the_pngs_in_the_run_folder_show_data(run_dir, capsys):
    assert main(["plot", str(run_dir)]) == 0
    out = capsys.readouterr().out
    for name in OUTPUTS:
        png = run_dir / name
        assert f"wrote {png}" in out
        assert png.read_bytes()[:8] == PNG_SIGNATURE
        assert image.imread(png).shape[0] > 300
        assert _coloured_fraction(png) > 0.03, name
    # the data themselves are drawn: the verdict lanes of this run (accepted green,
    # released grey) and the speed curve (blue) with the run's BPSC points (orange)
    assert _share_of(run_dir / "verdicts.png", "#2ca02c") > 0.02
    assert _share_of(run_dir / "verdicts.png", "#7f7f7f") > 0.002
    assert _share_of(run_dir / "speed_function.png", "#1f77b4") > 0.001
    assert _share_of(run_dir / "trajectories.png", "#2ca02c") > 0.002   # sent


def test_the_force_rendered_is_drawn(feedback_dir):
    written = plot_any(feedback_dir)
    assert feedback_dir / "force.png" in written
    data = load_run(feedback_dir)
    assert (np.linalg.norm(np.stack([data.col("force_x"), data.col("force_y"),
                                     data.col("force_z")], axis=1), axis=1) > 0).sum() > 20
    assert _share_of(feedback_dir / "force.png", "#000000", tol=0.1) > 0.002   # the norm


def test_the_clearances_drawn_are_those_of_what_was_sent():
    # the guard judged -1.3 mm at a station twice and refused it: the arm kept the
    # configuration of the last command sent (+2.0 mm), and a projection sent +0.5 mm
    judged = np.array([np.nan, 4.0, 2.0, -1.3, -1.3, 0.5, -0.2, 3.0])
    status = ["released", "accepted", "accepted", "rejected_station", "held_infeasible",
              "projected", "rejected_table", "accepted"]
    sent = sent_margins(judged, status)
    np.testing.assert_array_equal(sent, [np.nan, 4.0, 2.0, 2.0, 2.0, 0.5, 0.5, 3.0])
    assert np.nanmin(sent) >= 0


def test_plots_go_to_another_folder_with_out(run_dir, tmp_path):
    written = plot_any(run_dir, tmp_path)
    assert sorted(p.name for p in written) == sorted(OUTPUTS)
    assert all(p.parent == tmp_path for p in written)
    with pytest.raises(InputError, match="existing folder"):
        plot_any(run_dir, tmp_path / "none")


def test_the_log_is_read_as_written(run_dir):
    data = load_run(run_dir)
    summary = json.loads((run_dir / "summary.json").read_text())
    assert len(data.t) == summary["cycles"]
    counts = {s: data.status.count(s) for s in set(data.status)}
    assert counts == summary["status_counts"]
    assert {"margin_table", "margin_self_collision"} <= set(data.columns)


def test_lanes():
    assert [lane_of(s) for s in ("accepted", "projected", "rejected_table", "held_infeasible",
                                 "released")] == ["accepted", "projected", "rejected", "held",
                                                  "released"]


def test_a_damaged_or_empty_log_is_one_line(tmp_path):
    folder = tmp_path / "run"
    folder.mkdir()
    (folder / "cycles.csv").write_text("t,status,engaged\n0,accepted,1\n")
    with pytest.raises(InputError, match="nothing to plot"):
        plot_any(folder)
    (folder / "cycles.csv").write_text("t,status,engaged\n0,accepted,1\n1,x\n2,y,1\n")
    with pytest.raises(InputError, match="line 3: 2 fields"):
        plot_any(folder)
    with pytest.raises(InputError, match="nothing to plot in"):
        plot_any(tmp_path)                       # a folder without cycles.csv
