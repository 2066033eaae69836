"""The plot of a study: time and wires cut per participant and strategy, and the paired
differences.

Left column: one group of bars per participant, one bar per strategy. Right column: the
difference first strategy - second strategy per participant (green where the first
strategy is lower, i.e. faster for time), with the mean difference and its confidence
interval for time, the median for counts and scores, and the paired tests in the title.
The second row shows wires cut (study files) or, failing that, the score (the wide thesis
table has no wires).
"""

from __future__ import annotations

import io
from pathlib import Path

import numpy as np
from matplotlib.backends.backend_agg import FigureCanvasAgg
from matplotlib.figure import Figure
from matplotlib.patches import Patch

from modelctl.experiment.atomic import write_atomic
from modelctl.experiment.paired import compare
from modelctl.experiment.table import StudyTable, load_table

COLOURS = ("#1f77b4", "#ff7f0e", "#2ca02c", "#9467bd", "#8c564b")
LEVEL = 0.9


def accepts(path: Path) -> bool:
    return path.is_file() and path.suffix.lower() in (".csv", ".txt")


def plot(path: Path, out: Path) -> Path:
    table = load_table(path)
    write_atomic(out, render_png(table))
    return out


def render_png(table: StudyTable) -> bytes:
    """The figure as PNG bytes."""
    rows = ["time_s"]
    second = next((m for m in ("wires_cut", "score") if m in table.values), None)
    if second is not None:
        rows.append(second)
    fig = Figure(figsize=(12, 4.2 * len(rows)), dpi=100, layout="constrained")
    FigureCanvasAgg(fig)
    axes = fig.subplots(len(rows), 2, squeeze=False, width_ratios=(3, 2))
    for r, measure in enumerate(rows):
        _bars(axes[r][0], table, measure)
        _differences(axes[r][1], table, measure)
    fig.suptitle(f"Study {Path(table.source).name}: {len(table.participants)} participants, "
                 f"strategies {', '.join(s.upper() for s in table.strategies)}")
    buf = io.BytesIO()
    fig.savefig(buf, format="png")
    return buf.getvalue()


_LABEL = {"time_s": "time (s)", "wires_cut": "wires cut", "score": "ease-of-use score (1-5)"}
_SHORT = {"time_s": "time difference (s)", "wires_cut": "difference in wires cut",
          "score": "score difference"}
_BETTER = {"time_s": "faster", "wires_cut": "more wires", "score": "higher score"}


def _bars(ax, table: StudyTable, measure: str) -> None:
    k = len(table.strategies)
    x = np.arange(len(table.participants))
    width = 0.8 / k
    for j, s in enumerate(table.strategies):
        ax.bar(x + (j - (k - 1) / 2) * width, table.column(measure, s), width,
               label=s.upper(), color=COLOURS[j % len(COLOURS)])
    ax.set_xticks(x, table.participants)
    ax.set_xlabel("participant")
    ax.set_ylabel(_LABEL[measure])
    ax.set_title(f"{_LABEL[measure].capitalize()} per participant and strategy")
    if measure != "time_s":
        ax.yaxis.get_major_locator().set_params(integer=True)
    top = np.nanmax([np.nanmax(table.column(measure, s)) for s in table.strategies])
    ax.set_ylim(0, top * 1.25)                    # headroom for the legend
    ax.legend(ncols=k, loc="upper left")
    ax.grid(axis="y", alpha=0.3)


def _differences(ax, table: StudyTable, measure: str) -> None:
    if len(table.strategies) < 2:
        ax.text(0.5, 0.5, "one strategy only: no paired differences", ha="center",
                transform=ax.transAxes)
        ax.set_axis_off()
        return
    a, b = table.strategies[:2]
    res = compare(measure, a, b, table.participants, table.column(measure, a),
                  table.column(measure, b), level=LEVEL, ordinal=measure != "time_s")
    d = table.column(measure, a) - table.column(measure, b)
    x = np.arange(len(table.participants))
    better_low = measure == "time_s"
    good, bad = "#2ca02c", "#d62728"
    colours = ["grey" if v == 0 else good if (v < 0) == better_low else bad
               for v in np.nan_to_num(d)]
    ax.bar(x, d, 0.6, color=colours)
    ax.axhline(0.0, color="black", linewidth=0.8)
    title = f"{a.upper()} - {b.upper()} per participant"
    handles = [Patch(color=good, label=f"{a.upper()} {_BETTER[measure]}"),
               Patch(color=bad, label=f"{b.upper()} {_BETTER[measure]}")]
    if res is not None:
        if res.mean_difference is not None and res.ci is not None:
            ax.axhline(res.mean_difference, color="black", linestyle="--",
                       label=f"mean {res.mean_difference:+.1f}")
            ax.axhspan(res.ci.lower, res.ci.upper, color="grey", alpha=0.2,
                       label=f"{LEVEL:.0%} interval of the mean")
            title += f"\npaired t p = {res.t_test_p:.3f}" if res.t_test_p is not None else ""
            title += f", Wilcoxon p = {res.wilcoxon.p:.3f}"
        else:
            ax.axhline(res.median_difference, color="black", linestyle="--",
                       label=f"median {res.median_difference:+g}")
            title += f"\nWilcoxon p = {res.wilcoxon.p:.3f}"
            if res.sign_test_p is not None:
                title += f", sign test p = {res.sign_test_p:.3f}"
    lines, _ = ax.get_legend_handles_labels()
    ax.legend(handles=[*handles, *lines], loc="best", fontsize="small")
    if measure != "time_s":
        ax.yaxis.get_major_locator().set_params(integer=True)
    ax.set_xticks(x, table.participants)
    ax.set_xlabel("participant")
    ax.set_ylabel(_SHORT[measure])
    ax.set_title(title)
    ax.grid(axis="y", alpha=0.3)
