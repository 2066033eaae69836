"""Exact pairs (issue 12): the rule's cost per call with convex hulls alone or hulls then
meshes, its false alarms, and the whole guard's cost on the UR5 and the Panda.

For each arm of example-robot-data the URDF is copied to a temporary folder and fitted
with ``modelctl spheres fit --samples 2000`` (the pairs the spheres cannot resolve go into
``exact``); then on 2000 configurations drawn inside the joint limits:

- the exact-pair rule alone, one hull per element and the convex pieces the fit stored (the
  guard's since issue 21; until then hulls then coal on the meshes): µs per call,
  and its false alarms: configurations it rejects although every element pair's mesh
  distance is at least the safety distance;
- ``guard.check`` (no QP) per call, with and without the exact rule (the same spheres),

each beside its ratio to the reference (one Pinocchio FK + frame Jacobian) of this run.
"""

from __future__ import annotations

import contextlib
import io
import shutil
import tempfile
import time
from pathlib import Path

import numpy as np

from bench.reference import ratio, reference_us
from modelctl.cli import main as cli
from modelctl.config import load_config
from modelctl.model import RobotModel
from modelctl.safety.guard import SafetyGuard
from modelctl.safety.rules import ExactPairs
from modelctl.safety.state import SafetyState

SAMPLES = 2000


def _per_call_us(f, n: int) -> float:
    """Median over 5 passes of the mean µs per call of ``f(i)``, i = 0 .. n - 1."""
    times = []
    for _ in range(5):
        t0 = time.perf_counter()
        for i in range(n):
            f(i)
        times.append((time.perf_counter() - t0) / n * 1e6)
    return float(np.median(times))


def _rule_figures(model: RobotModel, rule: ExactPairs, Q: np.ndarray, mesh_apart: np.ndarray
                  ) -> tuple[float, float]:
    state = SafetyState(model, None)
    placements = [state.evaluate(q, q, 0.01).placements.copy() for q in Q]
    us = _per_call_us(lambda i: rule.evaluate(Q[i], placements[i]), len(Q))
    margins = np.array([rule.evaluate(q, p) for q, p in zip(Q, placements, strict=True)])
    false = np.count_nonzero((margins < 0) & mesh_apart) / max(1, np.count_nonzero(mesh_apart))
    return us, false


def main() -> None:
    from tests.modelctl.anyarm.conftest import ARMS, share_dir
    from tests.modelctl.anyarm.test_exact_pairs import coal_distances
    ref = reference_us()
    print(f"reference (FK + frame Jacobian): {ref:.2f} µs")
    share = share_dir()
    print("| arm | exact pairs (element pairs) | rule, hulls only | false alarms | rule, convex "
          "pieces (the guard's, issue 21) | false alarms | guard.check with exact | without |")
    for name in sorted(ARMS):
        with tempfile.TemporaryDirectory() as tmp:
            urdf = Path(tmp) / Path(ARMS[name]).name
            shutil.copy(share / "example-robot-data" / ARMS[name], urdf)
            with contextlib.redirect_stdout(io.StringIO()):
                cli(["spheres", "fit", "--urdf", str(urdf), "--package-dir", str(share),
                     "--samples", str(SAMPLES), "--json"])
            cfg = load_config(urdf, required=True)
            model = RobotModel.from_urdf(urdf, [share], cfg.model.lock)
            sc = cfg.safety.self_collision
            Q = model.sample(np.random.default_rng(3), SAMPLES)
            mesh = ExactPairs.from_settings(model, sc)          # the stored convex pieces
            hull = ExactPairs(model, sc.exact, sc.exact_distance, pieces=False)
            apart = coal_distances(model, mesh, Q).min(axis=1) >= sc.exact_distance
            t_hull, f_hull = _rule_figures(model, hull, Q, apart)
            t_mesh, f_mesh = _rule_figures(model, mesh, Q, apart)
            guard = SafetyGuard.from_config(model, cfg, qp=False)
            points = tuple(model.frame_id(n) for n in cfg.safety.table.points)
            plain = SafetyGuard(model, [r for r in guard.rules if r.name != "exact_pairs"],
                                guard.spheres, points, guard.settings)
            t_guard = _per_call_us(lambda i, g=guard, Q=Q: g.check(Q[i], Q[i], 0.01), len(Q))
            t_plain = _per_call_us(lambda i, g=plain, Q=Q: g.check(Q[i], Q[i], 0.01), len(Q))
            pairs = ", ".join(f"{a}-{b}" for a, b in sc.exact)
            print(f"| {name} | {pairs} ({mesh.rows}) | {t_hull:.1f} µs ({ratio(t_hull, ref)}) "
                  f"| {100 * f_hull:.1f} % | {t_mesh:.1f} µs ({ratio(t_mesh, ref)}) | "
                  f"{100 * f_mesh:.1f} % | {t_guard:.1f} µs ({ratio(t_guard, ref)}) | "
                  f"{t_plain:.1f} µs ({ratio(t_plain, ref)}) |")
