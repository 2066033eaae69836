"""The reference every benchmark figure is divided by: one Pinocchio FK + frame Jacobian.

This machine is shared and its speed varies 2–6× between runs, so each benchmark times this
reference in the same run and prints its figures beside their ratio to it; ratios compare
across runs, raw times do not.
"""

from __future__ import annotations

import time

import numpy as np

from modelctl.model import RobotModel, forward, frame_jacobian
from modelctl.resources import ARM_URDF, shipped_urdf


def reference_us(calls: int = 2000, blocks: int = 15) -> float:
    """Median µs of ``forward`` + ``frame_jacobian`` (tcp) on the shipped arm."""
    model = RobotModel.from_urdf(shipped_urdf(ARM_URDF))
    ws = model.workspace()
    frame = model.frame_id("tcp")
    rng = np.random.default_rng(0)
    qs = rng.uniform(model.lower, model.upper, size=(calls, model.nv))
    times = []
    for _ in range(blocks):
        t0 = time.perf_counter()
        for q in qs:
            forward(model, ws, q)
            frame_jacobian(model, ws, q, frame)
        times.append((time.perf_counter() - t0) / calls * 1e6)
    return float(np.median(times))


def ratio(value_us: float, ref_us: float) -> str:
    """``value`` as a multiple of the reference, for printing beside the figure."""
    return f"{value_us / ref_us:.1f}× ref"
