"""Sphere fitting (`modelctl spheres fit`): candidate covers, greedy choice, certificates.

For the shipped Schunk arm and, from example-robot-data, the UR5 and the Panda: the time to
compute every element's candidate covers (surface refinement, slabs, clustering, union
volumes), to choose a model within the default budget, and to certify its enclosure, each
beside its ratio to the reference (one Pinocchio FK + frame Jacobian) timed in this run.
"""

from __future__ import annotations

import time

from bench.reference import ratio, reference_us
from modelctl.model import RobotModel
from modelctl.resources import ARM_URDF, shipped_urdf
from modelctl.safety.enclosure import check_enclosure
from modelctl.safety.fitting import Fitter
from modelctl.safety.refine import sphere_model


def _arms() -> list[tuple[str, RobotModel]]:
    arms = [("schunk_5dof", RobotModel.from_urdf(shipped_urdf(ARM_URDF)))]
    try:
        from tests.modelctl.anyarm.conftest import ARMS, share_dir
    except ImportError:         # run from outside the repository
        return arms
    share = share_dir()
    for name in sorted(ARMS):
        arms.append((name, RobotModel.from_urdf(share / "example-robot-data" / ARMS[name])))
    return arms


def main() -> None:
    ref = reference_us()
    print(f"reference (FK + frame Jacobian): {ref:.2f} µs")
    print("| arm | elements | candidates (s) | choose (s) | spheres | certify (s) |")
    for name, model in _arms():
        t0 = time.perf_counter()
        fitter = Fitter(model, 0.002)
        t_cand = time.perf_counter() - t0
        t0 = time.perf_counter()
        fitted = fitter.choose(64)
        t_choose = time.perf_counter() - t0
        spheres = sphere_model(model, fitted, 0.002, 0.005, ())
        t0 = time.perf_counter()
        ok = all(e.ok for e in check_enclosure(model, spheres))
        t_cert = time.perf_counter() - t0
        print(f"| {name} | {len(fitter.elements)} | {t_cand:.2f} ({ratio(t_cand * 1e6, ref)}) "
              f"| {t_choose:.2f} | {spheres.size} | {t_cert:.2f} (certified: {ok}) |")
