"""Plots of the experiment, one kind per module of this package.

A kind is a module listed in :data:`KINDS` that exposes ``accepts(path) -> bool`` (can it
plot this input?) and ``plot(path, out)``: a kind of a file input writes one PNG ``out``
and returns its path; a kind with ``WRITES_FOLDER = True`` (a run folder: ``run``) writes
several PNG files into the folder ``out`` and returns their paths. The ``modelctl plot``
command gives its input to the first kind that accepts it (:func:`plot_any`). Figures are
drawn with matplotlib's Agg canvas (no display, no pyplot state) and written atomically.
To add a kind, add a module and list it here.
"""

from __future__ import annotations

import importlib
from pathlib import Path
from types import ModuleType

from modelctl.errors import InputError

#: Modules of this package, tried in order.
KINDS: tuple[str, ...] = ("run", "study")


def kind_for(path: Path) -> ModuleType:
    for name in KINDS:
        module = importlib.import_module(f"{__name__}.{name}")
        if module.accepts(path):
            return module
    raise InputError(f"nothing to plot in {path}: give a study file, a per-participant "
                     "table (CSV) or a run folder (with cycles.csv)")


def plot_path(path: str | Path, out: str | Path | None = None) -> Path:
    """Plot ``path`` with the first kind that accepts it; the PNG goes beside the input
    (same name, ``.png``) unless ``out`` is given."""
    path = Path(path)
    if not path.exists():
        raise InputError(f"{path} does not exist: give a study file (CSV)")
    kind = kind_for(path)
    if getattr(kind, "WRITES_FOLDER", False):
        raise InputError(f"{path} is a run folder: its plots go into a folder (plot_any)")
    target = Path(out) if out is not None else path.with_suffix(".png")
    if target.suffix.lower() != ".png":
        raise InputError(f"{target}: the output must be a .png file")
    if not target.parent.is_dir():
        raise InputError(f"the folder of {target} does not exist: create it first")
    return kind.plot(path, target)


def plot_any(path: str | Path, out: str | Path | None = None) -> list[Path]:
    """Plot a study file (one PNG beside it, or ``out``) or a run folder (its PNG files in
    the folder, or in the folder ``out``); the paths written."""
    path = Path(path)
    if not path.exists():
        raise InputError(f"{path} does not exist: give a study file (CSV) or a run folder")
    kind = kind_for(path)
    if not getattr(kind, "WRITES_FOLDER", False):
        return [plot_path(path, out)]
    target = Path(out) if out is not None else path
    if not target.is_dir():
        raise InputError(f"--out {target}: the plots of a run folder go into a folder; "
                         "give an existing folder")
    return list(kind.plot(path, target))
