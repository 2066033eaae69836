"""The plots of a run folder (``runs/<stamp>-<strategy>-seed<N>/``, from ``modelctl teleop``
or ``modelctl experiment --runs``): four PNG files written into the folder.

- ``trajectories.png``: per joint, the strategy's command, the smoothed command (eq. 7.2),
  the configuration sent (after the rate limit and the guard) and the measured position,
  over loop time; the commands are drawn only while the deadman holds the arm engaged.
- ``clearance.png``: the clearances of the configuration *sent*, over time, in mm: table
  clearance, self-collision distance and each station's distance, each minus its required
  margin, so 0 (the red line) is the threshold the guard keeps. ``cycles.csv`` logs the
  margins of the command the guard *judged*; where it refused one (rejected, held), the arm
  was sent the configuration it already had, whose clearances are those of the last
  command sent (:func:`sent_margins`): the lines carry them, and the refused proposals are
  marked apart (crosses, below the threshold). Before the first command sent the
  clearances are unknown (a gap).
- ``verdicts.png``: a timeline of the guard's verdicts, one lane per kind (accepted,
  projected, rejected, held, released), with the share of cycles of each.
- ``force.png`` (a log with force columns): the force rendered on the stylus per cycle
  (N, the device frame: x, y, z and the norm), with the share of cycles that felt one;
  all zero when force feedback was off.
- ``speed_function.png``: the BPSC speed function of eq. 6.5 (thesis Figure 6.1, in the
  reading of erratum E7) for the ``[strategy.bpsc]`` settings beside the shipped URDF,
  with its half-speed point and Δθmax; for a BPSC run (the folder's name says
  ``-bpsc-``), the base speeds the strategy commanded against the master's waist
  displacement since the last engage are drawn over it.

The input is ``cycles.csv`` (columns: :mod:`modelctl.loop.runlog`).
"""

from __future__ import annotations

import csv
import io
import re
from pathlib import Path

import numpy as np
from matplotlib.backends.backend_agg import FigureCanvasAgg
from matplotlib.figure import Figure

from modelctl.errors import InputError
from modelctl.experiment.atomic import write_atomic

#: this kind writes several PNG files into a folder (``modelctl plot RUN_DIR``)
WRITES_FOLDER = True
OUTPUTS = ("trajectories.png", "clearance.png", "verdicts.png", "force.png",
           "speed_function.png")
#: the force columns of ``cycles.csv`` (N, the stylus frame; modelctl.loop.runlog)
FORCE_COLUMNS = ("force_x", "force_y", "force_z")
#: verdicts whose command was sent (the others: the arm kept the configuration last sent)
SENT = ("accepted", "projected")
LANES = ("accepted", "projected", "rejected", "held", "released")
LANE_COLOURS = {"accepted": "#2ca02c", "projected": "#1f77b4", "rejected": "#d62728",
                "held": "#ff7f0e", "released": "#7f7f7f"}


def accepts(path: Path) -> bool:
    return path.is_dir() and (path / "cycles.csv").is_file()


class RunData:
    """The numeric columns of ``cycles.csv`` (NaN where empty) and its status column."""

    def __init__(self, columns: tuple[str, ...], values: np.ndarray, status: list[str],
                 source: Path) -> None:
        self.columns = columns
        self.values = values
        self.status = status
        self.source = source
        self._index = {c: k for k, c in enumerate(columns)}

    def __contains__(self, name: str) -> bool:
        return name in self._index

    def col(self, name: str) -> np.ndarray:
        return self.values[:, self._index[name]]

    def joints(self, prefix: str) -> list[str]:
        names = [c for c in self.columns if re.fullmatch(rf"{prefix}\d+", c)]
        return sorted(names, key=lambda c: int(c[len(prefix):]))

    @property
    def t(self) -> np.ndarray:
        return self.col("t")


def load_run(folder: Path) -> RunData:
    path = folder / "cycles.csv"
    try:
        with path.open(newline="", encoding="utf-8") as fh:
            rows = list(csv.reader(fh))
    except OSError as exc:
        raise InputError(f"cannot read {path}: {exc.strerror or exc}") from None
    if len(rows) < 3:
        raise InputError(f"{path} has {max(len(rows) - 1, 0)} cycle(s): nothing to plot")
    columns = tuple(rows[0])
    for needed in ("t", "status", "engaged"):
        if needed not in columns:
            raise InputError(f"{path}: no {needed!r} column; is this a modelctl run log?")
    si = columns.index("status")
    status = []
    values = np.full((len(rows) - 1, len(columns)), np.nan)
    for r, row in enumerate(rows[1:]):
        if len(row) != len(columns):
            raise InputError(f"{path} line {r + 2}: {len(row)} fields instead of "
                             f"{len(columns)} (damaged log)")
        status.append(row[si])
        for c, text in enumerate(row):
            if c != si and text != "":
                try:
                    values[r, c] = float(text)
                except ValueError:
                    raise InputError(f"{path} line {r + 2}: column {columns[c]} holds "
                                     f"{text!r}, not a number") from None
    return RunData(columns, values, status, path)


def plot(path: Path, out: Path) -> list[Path]:
    """Write the PNG files into the folder ``out`` (``force.png`` only for a log with the
    force columns); their paths."""
    data = load_run(path)
    figures = {"trajectories.png": trajectories, "clearance.png": clearance,
               "verdicts.png": verdicts, "force.png": force,
               "speed_function.png": speed_function}
    written = []
    for name in OUTPUTS:
        if name == "force.png" and not all(c in data for c in FORCE_COLUMNS):
            continue
        target = out / name
        write_atomic(target, _png(figures[name](data, path)))
        written.append(target)
    return written


def _png(fig: Figure) -> bytes:
    buf = io.BytesIO()
    fig.savefig(buf, format="png")
    return buf.getvalue()


def _figure(w: float, h: float) -> Figure:
    fig = Figure(figsize=(w, h), dpi=100, layout="constrained")
    FigureCanvasAgg(fig)
    return fig


_LINES = (("strategy_q", "strategy command", {"ls": "--", "lw": 1.0}),
          ("smoothed_q", "smoothed", {"lw": 1.2}),
          ("sent_q", "sent", {"lw": 1.6}),
          ("measured_q", "measured", {"lw": 1.4, "ls": ":", "color": "black"}))


def trajectories(data: RunData, folder: Path) -> Figure:
    names = data.joints("sent_q")
    if not names:
        raise InputError(f"{data.source}: no sent_q columns to plot")
    engaged = data.col("engaged") > 0.5
    fig = _figure(12, 2.2 * len(names) + 0.8)
    axes = fig.subplots(len(names), 1, sharex=True, squeeze=False)[:, 0]
    t = data.t
    for ax, sent in zip(axes, names, strict=True):
        j = sent[len("sent_q"):]
        for prefix, label, style in _LINES:
            name = f"{prefix}{j}"
            if name not in data:
                continue
            y = data.col(name).copy()
            if prefix in ("strategy_q", "smoothed_q"):
                y[~engaged] = np.nan               # not computed while released
            ax.plot(t, y, label=label, **style)
        ax.set_ylabel(f"q{j} (rad)")
        ax.grid(alpha=0.3)
    axes[0].legend(ncols=4, loc="upper right", fontsize="small")
    axes[-1].set_xlabel("loop time (s)")
    fig.suptitle(f"Joint trajectories: {folder.name}")
    return fig


def sent_margins(margins: np.ndarray, status: list[str]) -> np.ndarray:
    """The margins of the configuration sent, per cycle, from those of the command judged
    (``margins``) and the verdicts: a sent command's own (accepted, projected), else the
    last sent one's (the arm was sent what it had); NaN before the first. Exact for rules
    of the configuration alone (table, stations, self-collision)."""
    out = np.full_like(margins, np.nan)
    last = np.nan
    for k, st in enumerate(status):
        if st in SENT:
            last = margins[k]
        out[k] = last
    return out


def clearance(data: RunData, folder: Path) -> Figure:
    groups = [("table", ["margin_table"], "table clearance"),
              ("self_collision", ["margin_self_collision"], "self-collision distance"),
              ("stations", [c for c in data.columns if c.startswith("margin_station:")],
               "station distance")]
    groups = [g for g in groups if any(c in data for c in g[1])]
    if not groups:
        raise InputError(f"{data.source}: no margin_table, margin_self_collision or "
                         "margin_station:* columns to plot")
    fig = _figure(12, 2.6 * len(groups) + 0.8)
    axes = fig.subplots(len(groups), 1, sharex=True, squeeze=False)[:, 0]
    t = data.t
    refused = np.array([lane_of(st) in ("rejected", "held") for st in data.status])
    for ax, (_, cols, title) in zip(axes, groups, strict=True):
        lowest = np.inf
        refused_low = np.inf
        for c in cols:
            if c not in data:
                continue
            judged = data.col(c) * 1000.0
            y = sent_margins(judged, data.status)
            label = c.removeprefix("margin_").removeprefix("station:")
            (line,) = ax.plot(t, y, label=label, lw=1.2)
            if np.isfinite(y).any():
                lowest = min(lowest, float(np.nanmin(y)))
            # the refused proposals that would have crossed the threshold, apart
            bad = refused & (judged < 0.0)
            if bad.any():
                ax.plot(t[bad], judged[bad], "x", ms=4, color=line.get_color(), alpha=0.7)
                refused_low = min(refused_low, float(np.nanmin(judged[bad])))
        ax.axhline(0.0, color="red", ls="--", lw=1.0, label="threshold (required margin)")
        if np.isfinite(refused_low):
            ax.plot([], [], "x", color="black", label="refused proposal (not sent)")
        ax.set_ylabel("margin (mm)")
        low = f"; smallest sent {lowest:.1f} mm" if np.isfinite(lowest) else ""
        if np.isfinite(refused_low):
            low += f", refused down to {refused_low:.1f} mm"
        ax.set_title(f"{title} minus its required margin (0 = threshold){low}",
                     fontsize="medium")
        ax.legend(loc="upper right", fontsize="small", ncols=min(4, len(cols) + 2))
        ax.grid(alpha=0.3)
    axes[-1].set_xlabel("loop time (s)")
    fig.suptitle(f"Clearances kept by the guard (configuration sent): {folder.name}")
    return fig


FORCE_COLOURS = {"force_x": "#1f77b4", "force_y": "#2ca02c", "force_z": "#9467bd"}


def force(data: RunData, folder: Path) -> Figure:
    t = data.t
    f = np.stack([data.col(c) for c in FORCE_COLUMNS], axis=1)
    norm = np.linalg.norm(f, axis=1)
    felt = norm > 0
    fig = _figure(12, 4.2)
    ax = fig.subplots()
    for c in FORCE_COLUMNS:
        ax.plot(t, data.col(c), lw=1.0, color=FORCE_COLOURS[c], label=c.removeprefix("force_"))
    ax.plot(t, norm, lw=1.6, color="black", label="‖F‖")
    ax.set_xlabel("loop time (s)")
    ax.set_ylabel("force on the stylus (N)")
    ax.grid(alpha=0.3)
    ax.legend(loc="upper right", fontsize="small", ncols=4)
    if felt.any():
        what = (f"felt in {int(felt.sum())} of {len(t)} cycles "
                f"({100.0 * felt.mean():.1f} %), largest {float(norm.max()):.2f} N")
    else:
        what = "no force rendered (force feedback off, or nothing near a boundary)"
    ax.set_title(f"Force rendered on the master, device frame: {what}", fontsize="medium")
    fig.suptitle(f"Force feedback: {folder.name}")
    return fig


def lane_of(status: str) -> str:
    """The timeline lane of a verdict status (``rejected_table`` → ``rejected`` …)."""
    for lane in LANES:
        if status == lane or status.startswith(lane + "_"):
            return lane
    return "held" if status.startswith("held") else "rejected"


def _spans(mask: np.ndarray, t: np.ndarray, dt: float) -> list[tuple[float, float]]:
    """(start, width) of each run of True in ``mask`` (cycle k covers [t_k, t_k + dt))."""
    if not mask.any():
        return []
    edges = np.flatnonzero(np.diff(np.concatenate(([0], mask.astype(np.int8), [0]))))
    starts, ends = edges[0::2], edges[1::2]
    return [(float(t[s]), float(t[e - 1] - t[s] + dt)) for s, e in zip(starts, ends,
                                                                           strict=True)]


def verdicts(data: RunData, folder: Path) -> Figure:
    t = data.t
    dt = float(np.median(np.diff(t))) if len(t) > 1 else 0.01
    lanes = np.array([lane_of(s) for s in data.status])
    fig = _figure(12, 3.6)
    ax = fig.subplots()
    n = len(lanes)
    labels = []
    for k, lane in enumerate(LANES):
        mask = lanes == lane
        kinds = sorted({s for s, m in zip(data.status, mask, strict=True) if m and s != lane})
        ax.broken_barh(_spans(mask, t, dt), (k - 0.4, 0.8), color=LANE_COLOURS[lane])
        share = f"{int(mask.sum())} cycles, {100.0 * mask.sum() / n:.1f} %"
        labels.append(f"{lane}\n({share})" + (f"\n{', '.join(kinds)}" if kinds else ""))
    ax.set_yticks(range(len(LANES)), labels, fontsize="small")
    ax.set_ylim(-0.6, len(LANES) - 0.4)
    ax.invert_yaxis()
    ax.set_xlim(float(t[0]), float(t[-1]) + dt)
    ax.set_xlabel("loop time (s)")
    ax.grid(axis="x", alpha=0.3)
    ax.set_title(f"Verdicts of the safety guard per cycle: {folder.name}")
    return fig


def speed_function(data: RunData, folder: Path) -> Figure:
    from modelctl.resources import ARM_URDF, shipped_urdf
    from modelctl.teleop_settings import load_teleop_settings
    from strategies.speed import A, B, SpeedFunction, figure_6_1

    params = load_teleop_settings(shipped_urdf(ARM_URDF)).strategy("bpsc")
    vmax = float(params.get("max_speed", 0.315))
    dmax = float(params.get("max_displacement", 0.5))
    b, a = float(params.get("b", B)), float(params.get("a", A))
    f = SpeedFunction(vmax, dmax, b, a)
    x, v = figure_6_1(vmax, dmax, n=601, span=1.5, b=b, a=a)
    fig = _figure(9, 5.5)
    ax = fig.subplots()
    ax.plot(x, v, color="#1f77b4", lw=2.0, label="eq. 6.5 (erratum E7 reading)")
    half = f.half_speed_displacement()
    for sign in (-1.0, 1.0):
        ax.plot(sign * half, sign * vmax / 2, "o", color="black", ms=5)
    ax.plot([], [], "o", color="black", ms=5,
            label=f"half speed at |Δθ| = {half:.3f} rad (a·Δθmax/2π)")
    for sign in (-1.0, 1.0):
        ax.axvline(sign * dmax, color="grey", ls=":", lw=1.0)
        ax.axhline(sign * vmax, color="red", ls="--", lw=1.0)
    ax.plot([], [], color="red", ls="--", label=f"θ̇max = {vmax:g} rad/s")
    ax.plot([], [], color="grey", ls=":",
            label=f"Δθmax = {dmax:g} rad ({100 * f.at_max_displacement():.1f} % of θ̇max)")
    if _is_bpsc(folder) and "master_j1" in data and "strategy_q1" in data:
        d, w = _operating_points(data)
        if len(d):
            ax.plot(d, w, ".", color="#ff7f0e", ms=2, alpha=0.5,
                    label="this run: base command speed vs waist displacement")
    ax.set_xlabel("master waist displacement since engage Δθm0 (rad)")
    ax.set_ylabel("base speed θ̇s0 (rad/s)")
    ax.set_title(f"BPSC speed function (thesis Figure 6.1), b = {b:g}, a = {a:g}, "
                 f"c = {f.c:.4f}")
    ax.legend(loc="upper left", fontsize="small")
    ax.grid(alpha=0.3)
    return fig


def _is_bpsc(folder: Path) -> bool:
    return re.search(r"-bpsc-seed\d+", folder.name) is not None


def _operating_points(data: RunData) -> tuple[np.ndarray, np.ndarray]:
    """(waist displacement since the last engage, base command speed) while engaged."""
    t, m, q = data.t, data.col("master_j1"), data.col("strategy_q1")
    engaged = data.col("engaged") > 0.5
    start = engaged & ~np.concatenate(([False], engaged[:-1]))
    ref = np.full_like(m, np.nan)
    last = np.nan
    for k in range(len(m)):
        if start[k]:
            last = m[k]
        ref[k] = last if engaged[k] else np.nan
    dt = np.diff(t)
    speed = np.full_like(m, np.nan)
    ok = engaged[1:] & engaged[:-1] & (dt > 0)
    speed[1:][ok] = np.diff(q)[ok] / dt[ok]
    d = m - ref
    keep = np.isfinite(d) & np.isfinite(speed) & ~start
    return d[keep], speed[keep]
