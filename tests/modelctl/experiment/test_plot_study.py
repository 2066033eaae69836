"""The study plot: a real PNG beside the input that shows data."""

from __future__ import annotations

import numpy as np
import pytest
from matplotlib import image

from modelctl.errors import InputError
from modelctl.experiment.plots import plot_path
from modelctl.experiment.study import Trial, append_trial

PNG_SIGNATURE = b"\x89PNG\r\n\x1a\n"


@pytest.fixture
def small_study(tmp_path):
    path = tmp_path / "small.csv"
    rows = [("A", 80.0, 3, 120.0, 2), ("B", 95.5, 2, 60.0, 3), ("C", 70.0, 3, 140.0, 1)]
    for pid, t1, w1, t2, w2 in rows:
        append_trial(path, Trial(pid, "ppc", 1, t1, w1, 0, 3 - w1, 0))
        append_trial(path, Trial(pid, "bpsc", 2, t2, w2, 0, 3 - w2, 1))
    return path


def _coloured_fraction(png):
    pixels = image.imread(png)[..., :3]
    background = pixels[0, 0]
    return float(np.mean(np.any(np.abs(pixels - background) > 0.05, axis=-1)))


def test_plot_is_a_png_beside_the_input_that_shows_data(small_study):
    out = plot_path(small_study)
    assert out == small_study.with_suffix(".png") and out.is_file()
    assert out.read_bytes()[:8] == PNG_SIGNATURE
    pixels = image.imread(out)
    assert pixels.ndim == 3 and pixels.shape[0] > 400 and pixels.shape[1] > 800
    assert _coloured_fraction(out) > 0.08
    assert sorted(p.name for p in small_study.parent.iterdir()) == ["small.csv", "small.png"]


def _share_of(png, hex_colour):
    pixels = image.imread(png)[..., :3]
    rgb = np.array([int(hex_colour[i:i + 2], 16) / 255 for i in (1, 3, 5)])
    return float(np.mean(np.all(np.abs(pixels - rgb) < 0.02, axis=-1)))


def test_the_bars_of_both_strategies_and_of_the_differences_are_drawn(small_study):
    """The data are drawn, not just axes and legends: each strategy's bar colour and the
    colours of the differences (green: PPC better, red: BPSC better) cover real areas."""
    out = plot_path(small_study)
    for colour in ("#1f77b4", "#ff7f0e", "#2ca02c", "#d62728"):
        assert _share_of(out, colour) > 0.005, colour


def test_plot_refuses_bad_input(tmp_path, small_study):
    with pytest.raises(InputError, match="does not exist"):
        plot_path(tmp_path / "none.csv")
    with pytest.raises(InputError, match=r"must be a \.png"):
        plot_path(small_study, tmp_path / "x.jpg")
    with pytest.raises(InputError, match="nothing to plot"):
        plot_path(tmp_path)
