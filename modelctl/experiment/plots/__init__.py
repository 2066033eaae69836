"""Plots of the experiment, one kind per module of this package.

A kind is a module listed in :data:`KINDS` that exposes ``accepts(path) -> bool`` (can it
plot this input?) and ``plot(path, out) -> Path`` (write a PNG, return its path). The
``modelctl plot`` command gives its input to the first kind that accepts it. Figures are
drawn with matplotlib's Agg canvas (no display, no pyplot state) and written atomically.
To add a kind (e.g. the plots of a run folder), add a module and list it here.
"""

from __future__ import annotations

import importlib
from pathlib import Path
from types import ModuleType

from modelctl.errors import InputError

#: Modules of this package, tried in order.
KINDS: tuple[str, ...] = ("study",)


def kind_for(path: Path) -> ModuleType:
    for name in KINDS:
        module = importlib.import_module(f"{__name__}.{name}")
        if module.accepts(path):
            return module
    raise InputError(f"nothing to plot in {path}: give a study file or a per-participant "
                     "table (CSV)")


def plot_path(path: str | Path, out: str | Path | None = None) -> Path:
    """Plot ``path`` with the first kind that accepts it; the PNG goes beside the input
    (same name, ``.png``) unless ``out`` is given."""
    path = Path(path)
    if not path.exists():
        raise InputError(f"{path} does not exist: give a study file (CSV)")
    target = Path(out) if out is not None else path.with_suffix(".png")
    if target.suffix.lower() != ".png":
        raise InputError(f"{target}: the output must be a .png file")
    if not target.parent.is_dir():
        raise InputError(f"the folder of {target} does not exist: create it first")
    return kind_for(path).plot(path, target)
