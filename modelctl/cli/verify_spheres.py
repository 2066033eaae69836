"""``modelctl verify-spheres``: the sphere model (thesis §8.2) against the exact geometry.

Certifies that every collision geometry lies inside its link's spheres, then draws N
configurations inside the joint limits and compares the sphere verdict with exact checks
(coal through Pinocchio, cross-checked with python-fcl) on the same link pairs. Exit 0 when
no collision is missed and every geometry is enclosed, 1 otherwise (printing the worst
configuration or the failing geometry), 2 on bad input.

The enclosure certificate and the pruning proof are kept in the user's cache folder
(:mod:`modelctl.safety.proof_cache`, keyed by everything they read), so a second run on the
same URDF and ``.toml`` starts in about a second; ``--no-cache`` proves them again.
"""

from __future__ import annotations

import argparse
import math
import sys
import time
from collections.abc import Sequence
from pathlib import Path
from typing import TYPE_CHECKING

from modelctl.cli._common import add_urdf_argument, positive_int, print_json
from modelctl.resources import ARM_URDF, shipped_urdf

if TYPE_CHECKING:
    from modelctl.model import RobotModel
    from modelctl.safety.enclosure import Enclosure
    from modelctl.safety.proof_cache import ProofCache
    from modelctl.safety.settings import SelfCollisionSettings
    from modelctl.safety.spheres import SphereModel
    from modelctl.safety.verify import Verification


def register(sub: argparse._SubParsersAction) -> None:
    p = sub.add_parser("verify-spheres", help="check the sphere model against exact geometry",
                       description=__doc__)
    add_urdf_argument(p, ARM_URDF)
    p.add_argument("--samples", type=positive_int, default=100_000, metavar="N",
                   help="configurations drawn inside the joint limits (default 100000)")
    p.add_argument("--seed", type=int, default=0, metavar="S", help="random seed (default 0)")
    p.add_argument("--json", action="store_true", help="print one JSON object")
    p.add_argument("--threads", type=positive_int, default=2, metavar="N",
                   help="threads of coal's collision checks of the judge (default 2)")
    p.add_argument("--no-cache", action="store_true",
                   help="prove the enclosure and the pruning anew, without reading or writing "
                   "the user cache ($MODELCTL_CACHE_DIR, else ~/.cache/modelctl)")
    p.set_defaults(run=run)


def load(urdf: Path, package_dirs: Sequence[Path] = ()) -> tuple[RobotModel, SphereModel]:
    """The model and its sphere model, or one-line errors (missing file or section)."""
    model, spheres, _ = load_with_settings(urdf, package_dirs)
    return model, spheres


def load_with_settings(urdf: Path, package_dirs: Sequence[Path] = (),
                       cache: ProofCache | None = None
                       ) -> tuple[RobotModel, SphereModel, SelfCollisionSettings]:
    """:func:`load` and the ``[self_collision]`` settings (exact pairs, ignored pairs);
    ``cache`` keeps the pruning proof across runs."""
    from modelctl.config import load_config
    from modelctl.errors import ConfigError
    from modelctl.model import RobotModel
    from modelctl.safety.spheres import SphereModel
    from modelctl.urdf import read_urdf

    read_urdf(urdf)                  # a missing or broken URDF is named before its .toml
    cfg = load_config(urdf, required=True)
    model = RobotModel.from_urdf(urdf, package_dirs, cfg.model.lock)
    settings = cfg.safety.self_collision if cfg.safety is not None else None
    if settings is None:
        raise ConfigError(f"{cfg.path}: has no [self_collision] section, so there is no "
                          "sphere model to verify; run 'modelctl spheres fit --urdf "
                          f"{urdf}' to fit one")
    return model, SphereModel.from_settings(model, settings, cfg.path, cache=cache), settings


def _mm(value: float) -> str:
    return f"{value * 1e3:.3f} mm" if math.isfinite(value) else "n/a"


def _enclosure_line(e: Enclosure) -> str:
    return (f"  {e.name:<22} {e.kind:<8} {e.spheres:>2} spheres  {e.status:<14} "
            f"slack {_mm(e.slack):>11}  ({e.cubes} cubes)")


def _failures(enclosure: tuple[Enclosure, ...], v: Verification) -> list[str]:
    out = []
    for e in enclosure:
        if e.ok:
            continue
        if e.counterexample is not None:
            where = ", ".join(f"{c:.4f}" for c in e.counterexample)
            out.append(f"{e.name} {e.status}: its point ({where}) m in the {e.link} frame lies "
                       f"{_mm(e.slack)} outside every sphere of {e.link}")
        elif e.status == "uncertain":
            out.append(f"{e.name} not certified: its shallowest points touch the spheres of "
                       f"{e.link} (slack {_mm(e.slack)}, proven bound {_mm(e.bound)}); give "
                       "[self_collision] a clearance > 0")
        elif e.status == "not certifiable":
            out.append(f"{e.name}: its kind of geometry is not certifiable here")
        else:
            out.append(f"{e.name} {e.status}")
    if v.worst is not None:
        q = ", ".join(f"{x:.4f}" for x in v.worst.q)
        out.append(f"{v.missed} missed collision(s); worst q = [{q}]: {v.worst.pair} "
                   f"penetrate {_mm(v.worst.depth)} while the model's margin is "
                   f"{_mm(v.worst.sphere_margin)}")
    return out


def _print_text(urdf: Path, args: argparse.Namespace, spheres: SphereModel,
                enclosure: tuple[Enclosure, ...], v: Verification, elapsed: float) -> None:
    from modelctl.safety.enclosure import TOLERANCE, worst_by_link

    n = v.samples
    print(f"modelctl verify-spheres: {urdf}, {n} configurations inside the joint limits "
          f"(seed {args.seed})")
    print(f"sphere model: {spheres.size} spheres, {len(spheres.pair_i)} sphere pairs on "
          f"{len(spheres.body_pairs)} link pairs (buffer {_mm(spheres.buffer)}); exact: coal "
          f"via Pinocchio on the {v.checked_pairs} geometry pairs of those link pairs")
    print(f"pruning               {v.candidate_pairs - v.sphere_pairs} of {v.candidate_pairs} "
          "sphere pairs proven never to overlap within the joint limits and left out; "
          f"samples where the full model disagrees: {v.pruning_disagreements}")
    print(f"enclosure (branch and bound on cubes, slack tolerance {_mm(TOLERANCE)}; "
          "slack < 0: the shallowest point is that deep inside a sphere):")
    for e in enclosure:
        print(_enclosure_line(e))
    worst = ", ".join(f"{link} {_mm(s)}" for link, s in worst_by_link(enclosure).items())
    print(f"  worst slack per link: {worst}")
    if v.exact_pairs:
        print(f"exact pairs           {len(v.exact_pairs)} checked on their geometry by the "
              f"guard: {', '.join(v.exact_pairs)}")
    print(f"judged                {len(v.judged_pairs)} link pairs (every pair not joined by a "
          f"joint" + (f", except {', '.join(v.always_ignored)}: ignored, in collision in "
                      "every sample)" if v.always_ignored else ")"))
    print(f"geometry collisions   {v.geometry_collisions} ({v.geometry_collisions / n:.2%})")
    print(f"sphere rejections     {v.sphere_rejections} ({v.sphere_rejections / n:.2%})"
          + (f"; exact-pair rejections {v.exact_rejections} ({v.exact_rejections / n:.2%})"
             if v.exact_pairs else ""))
    print(f"missed collisions     {v.missed}"
          + (f"  by link pair: {v.missed_by_pair}" if v.missed_by_pair else ""))
    free = n - v.geometry_collisions
    print(f"false alarms          {v.false_alarms} ({v.false_alarm_rate:.2%} of samples"
          + (f", {v.false_alarms / free:.2%} of the collision-free ones)" if free else ")"))
    c = v.conservativeness
    gap = c.gap
    print(f"conservativeness      first {c.configurations} configurations, geometry distance "
          f"- sphere distance (sphere margin + buffer), where the geometry is apart "
          f"({c.apart}):")
    if gap["min"] is not None:
        print(f"                      min {_mm(gap['min'])}, median {_mm(gap['median'])}, "
              f"max {_mm(gap['max'])}")
    print(f"                      sphere distance above geometry distance: {c.violations}; "
          f"coal collision verdicts contradicting coal distances: {c.coal_contradictions}")
    x = v.crosscheck
    sep, mind = x.separation_diff, x.min_distance_diff
    print(f"coal vs python-fcl    first {x.configurations} configurations, {x.pair_checks} "
          f"pair checks: {x.collision_disagreements} collision disagreements")
    if x.penetration_max_diff is not None:
        print(f"                      penetration depth |fcl - coal| max "
              f"{x.penetration_max_diff:.2e} m")
    if sep["max"] is not None:
        print(f"                      separation |fcl - coal| median {sep['median']:.2e} m, "
              f"max {sep['max']:.2e} m; smallest distance per configuration: median "
              f"{mind['median']:.2e} m, max {mind['max']:.2e} m")
    print(f"                      fcl closer than coal: {x.fcl_closer}; fcl farther: "
          f"{x.fcl_farther}, of which coal's witness points on both solids refute "
          f"{x.coal_witnessed}; {'consistent' if x.consistent else 'INCONSISTENT'}")
    t = v.timings
    print(f"time                  {elapsed:.1f} s (spheres {t['spheres']:.2f} s, exact pairs "
          f"{t['exact_pairs']:.2f} s, coal "
          f"collisions {t['coal_collisions']:.2f} s, coal distances "
          f"{t['coal_distances']:.2f} s, fcl {t['fcl_crosscheck']:.2f} s)")


def run(args: argparse.Namespace) -> int:
    import numpy as np

    from modelctl.safety.enclosure import check_enclosure, worst_by_link
    from modelctl.safety.proof_cache import ProofCache
    from modelctl.safety.rules import ExactPairs
    from modelctl.safety.verify import verify

    t0 = time.perf_counter()
    urdf = args.urdf if args.urdf is not None else shipped_urdf(ARM_URDF)
    cache = None if args.no_cache else ProofCache()
    model, spheres, settings = load_with_settings(urdf, args.package_dir, cache)
    exact = (ExactPairs.from_settings(model, settings, where=str(urdf))
             if settings.exact else None)
    enclosure = check_enclosure(model, spheres, cache=cache)
    t_enclosure = time.perf_counter() - t0
    Q = model.sample(np.random.default_rng(args.seed), args.samples)
    v = verify(model, spheres, Q, exact_pairs=exact, ignore=settings.ignore,
               threads=args.threads)
    elapsed = time.perf_counter() - t0
    enclosure_ok = all(e.ok for e in enclosure)
    ok = enclosure_ok and v.missed == 0 and v.pruning_disagreements == 0
    failures = _failures(enclosure, v)
    if args.json:
        slack = {link: (s if math.isfinite(s) else None)
                 for link, s in worst_by_link(enclosure).items()}
        print_json({"urdf": str(urdf), "seed": args.seed, **v.as_dict(),
                    "enclosure_ok": enclosure_ok, "enclosure_worst_slack_m": slack,
                    "enclosure": [e.as_dict() for e in enclosure],
                    "crosscheck_consistent": v.crosscheck.consistent, "ok": ok,
                    "failures": failures,
                    "time_s": {"total": elapsed, "enclosure": t_enclosure},
                    "proof_cache": (None if cache is None else
                                    {"folder": str(cache.folder), "read": cache.hits,
                                     "written": cache.stored})})
    else:
        _print_text(urdf, args, spheres, enclosure, v, elapsed)
        for line in failures:
            print(f"FAILED: {line}")
        if ok:
            print("no missed collisions; every collision geometry is enclosed by its spheres")
    if not ok and not args.json:
        print(f"modelctl verify-spheres: {failures[0]}"
              + (f" (and {len(failures) - 1} more)" if len(failures) > 1 else ""),
              file=sys.stderr)
    return 0 if ok else 1
