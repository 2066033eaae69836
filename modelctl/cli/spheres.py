"""``modelctl spheres fit``: a sphere model for any URDF, fitted, certified and written.

Fits spheres to every collision element of the URDF (meshes and primitives,
:mod:`modelctl.safety.fitting`), proposes the link pairs to ignore from sampled
configurations (:mod:`modelctl.safety.acm`), certifies the enclosure
(:mod:`modelctl.safety.enclosure`) and writes the ``[self_collision]`` section into the
``.toml`` beside the URDF (created with a ``[model]`` and a ``[table]`` to check if
missing; atomically). Exit 0 when the written (or kept) model is certified, 1 when not, 2 on
bad input.

Re-fitting never makes a model worse: when the ``.toml`` already has a certified sphere
model, both are judged on the same samples (missed collisions first, then false alarms
of spheres and exact pairs together, against coal on every pair but the always-colliding
ones), and the existing one is kept (nothing written) unless the fitted one is certified
and better, or ``--replace`` is given.

Which link pairs are not checked by spheres (issues 12, 21; docs/any-arm.md):

- ``ignore``: only pairs in collision in *every* sample (MoveIt's "always"): no
  configuration of the arm separates them, so checking them would refuse every command;
- ``exact``: pairs the spheres serve badly, checked by the guard on convex pieces of their
  collision geometry instead (:mod:`modelctl.safety.rules.exact_pairs`; the pieces'
  cuts are written as ``[[self_collision.pieces]]``): every pair whose spheres overlap in
  at least half the samples where its geometry is apart, then, greedily, the pairs whose
  move lowers the false alarms most per GJK iteration, while the rate is above
  ``--false-alarms`` and the cost within ``--exact-budget``
  (:mod:`modelctl.safety.exact_choice`); the spheres are then refined without them.
  The pieces contain the geometry, so no pair that can collide goes unprotected.
"""

from __future__ import annotations

import argparse
import math
import time
import tomllib
from pathlib import Path
from typing import TYPE_CHECKING

from modelctl.cli._common import add_urdf_argument, load_arm, positive_int, print_json
from modelctl.errors import ModelctlError
from modelctl.resources import ARM_URDF

if TYPE_CHECKING:
    from modelctl.model import RobotModel
    from modelctl.safety.acm import PairSamples
    from modelctl.safety.settings import SelfCollisionSettings
    from modelctl.safety.spheres import SphereModel

#: default of ``--exact-buffer`` (m). With 5 mm, exact geometry alone refuses 8.1 % of the
#: Panda's samples (its fingers are within 5 mm in 5.9 %) and 3.8 % of the UR5's; with
#: 2 mm, 3.3 % and 1.6 % (docs/performance.md, "Any arm (issue 21)")
EXACT_BUFFER = 0.002
#: default of ``--exact-budget`` (modelctl.safety.exact_choice.BUDGET, not imported here:
#: the parser imports nothing heavy)
EXACT_BUDGET = 40.0


def _nonnegative(text: str) -> float:
    try:
        value = float(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f"'{text}' is not a number") from None
    if not math.isfinite(value) or value < 0:
        raise argparse.ArgumentTypeError(f"{text} must be a finite number >= 0 (m)")
    return value


def _iterations(text: str) -> float:
    try:
        value = float(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f"'{text}' is not a number") from None
    if not math.isfinite(value) or value < 0:
        raise argparse.ArgumentTypeError(f"{text} must be a finite number >= 0 (GJK iterations "
                                         "per check; 0: spheres only)")
    return value


def _fraction(text: str) -> float:
    value = _nonnegative(text)
    if value > 1:
        raise argparse.ArgumentTypeError(f"{text} must be a fraction between 0 and 1")
    return value


def register(sub: argparse._SubParsersAction) -> None:
    p = sub.add_parser("spheres", help="fit a sphere model to the URDF's collision geometry",
                       description=__doc__)
    inner = p.add_subparsers(dest="spheres_command", metavar="ACTION")
    inner.required = True
    f = inner.add_parser("fit", help="fit, certify and write [self_collision]",
                         description=__doc__)
    add_urdf_argument(f, ARM_URDF)
    f.add_argument("--clearance", type=_nonnegative, default=0.002, metavar="M",
                   help="every point of the geometry lies this deep inside (m, default 0.002)")
    f.add_argument("--buffer", type=_nonnegative, default=0.005, metavar="M",
                   help="spheres collide closer than r_i + r_j + buffer (m, default 0.005)")
    f.add_argument("--max-spheres", type=positive_int, default=64, metavar="N",
                   help="sphere budget for the whole arm (default 64)")
    f.add_argument("--samples", type=positive_int, default=10000, metavar="N",
                   help="configurations for the ignore proposal and the false-alarm "
                   "refinement (default 10000)")
    f.add_argument("--false-alarms", type=_fraction, default=0.03, metavar="F",
                   help="refine spheres and choose exact pairs until at most this fraction of "
                   "the samples are false alarms, within the budgets (default 0.03)")
    f.add_argument("--exact-buffer", type=_nonnegative, default=EXACT_BUFFER, metavar="M",
                   help="an exact pair (checked on convex pieces of its geometry) is in "
                   f"collision closer than this (m, default {EXACT_BUFFER})")
    f.add_argument("--exact-budget", type=_iterations, default=EXACT_BUDGET, metavar="N",
                   help="GJK runs per guard check the exact pairs may cost, on average over "
                   f"the samples (default {EXACT_BUDGET:g}; 0: spheres only)")
    f.add_argument("--seed", type=int, default=0)
    f.add_argument("--dry-run", action="store_true", help="print the section, write nothing")
    f.add_argument("--replace", action="store_true",
                   help="write the fitted model even where the existing one judges better")
    f.add_argument("--json", action="store_true", help="print one JSON object")
    f.set_defaults(run=run_fit)


def _table_height(model: RobotModel, spheres: SphereModel) -> float:
    """0, or just below the lowest sphere of the first moving body if that is lower."""
    first = [k for k in range(spheres.size) if spheres.joints[k] == 1]
    if not first:
        return 0.0
    import numpy as np

    from modelctl.model import forward

    ws = model.workspace()
    lows = []
    for q in model.sample(np.random.default_rng(1), 64):
        forward(model, ws, q)
        M = ws.data.oMi[1]
        for k in first:
            z = (np.array(M.rotation) @ spheres.local[k] + np.array(M.translation))[2]
            lows.append(z - spheres.radii[k])
    return float(min(0.0, round(min(lows) - 0.011, 3)))


def _judge(model: RobotModel, spheres: SphereModel, settings: SelfCollisionSettings,
           samples: PairSamples, always: tuple[tuple[str, str], ...]) -> tuple[int, float]:
    """(missed collisions, false-alarm rate) of spheres and exact pairs together on the
    fitting samples, judged on every sampled pair but the ``always`` colliding ones."""
    import numpy as np

    from modelctl.kinematics.chain import Chain
    from modelctl.safety.rules import ExactPairs

    margin, _ = spheres.batch_min(Chain.from_model(model), samples.q, pairs=False)
    rejected = margin < 0.0
    if settings.exact:
        rejected |= ExactPairs.from_settings(model, settings).batch_margin(samples.q) < 0.0
    skip = {frozenset(p) for p in always}
    judged = [k for k, p in enumerate(samples.pairs) if frozenset(p) not in skip]
    hit = samples.hits[:, judged].any(axis=1) if judged else np.zeros(len(margin), bool)
    return int((~rejected & hit).sum()), float((rejected & ~hit).mean())


def _existing(model: RobotModel, path: Path, samples: PairSamples,
              always: tuple[tuple[str, str], ...]) -> dict[str, object] | None:
    """The sphere model already beside the URDF, judged as :func:`_judge` judges the fitted
    one (None: no readable, certified ``[self_collision]`` with spheres there)."""
    from modelctl.safety.enclosure import check_enclosure
    from modelctl.safety.settings import _self_collision
    from modelctl.safety.spheres import SphereModel

    if not path.exists():
        return None
    try:
        raw = tomllib.loads(path.read_text()).get("self_collision")
        if not raw or not raw.get("spheres"):
            return None
        settings = _self_collision(path, raw)
        spheres = SphereModel.from_settings(model, settings, path)
        certified = all(r.ok for r in check_enclosure(model, spheres))
        missed, rate = _judge(model, spheres, settings, samples, always)
    except (ModelctlError, tomllib.TOMLDecodeError, ValueError):
        return None                  # unreadable: the fitted model replaces it
    if not certified:
        return None
    return {"spheres": spheres.size, "missed": missed, "false_alarm_rate": rate}


def run_fit(args: argparse.Namespace) -> int:
    from modelctl.config import config_path_for
    from modelctl.safety.enclosure import check_enclosure
    from modelctl.safety.fit_model import FitOptions, fit_model
    from modelctl.safety.fitting import SPACING
    from modelctl.safety.settings import _self_collision
    from modelctl.safety.sphere_file import (
        default_sections,
        replace_self_collision,
        self_collision_text,
        write_atomically,
    )
    from modelctl.safety.spheres import SphereModel

    t0 = time.perf_counter()
    model, _ = load_arm(args, ARM_URDF)
    path = config_path_for(model.urdf.path)
    n = args.samples
    result = fit_model(model, FitOptions(
        clearance=args.clearance, buffer=args.buffer, exact_buffer=args.exact_buffer,
        max_spheres=args.max_spheres, samples=n, seed=args.seed, target=args.false_alarms,
        budget=args.exact_budget))
    judged, evidence, samples = result.judged, result.evidence, result.samples
    ignore = tuple((e.a, e.b) for e in evidence if e.kind == "always")
    t_total_fit = time.perf_counter() - t0
    note = (f"(clearance {args.clearance} m, budget {args.max_spheres}, spacing {SPACING} m, "
            f"{n} samples, seed {args.seed}; false alarms on those samples "
            f"{100 * result.false_alarm_rate:.2f} %)")
    text_section = self_collision_text(model, judged.fitted, evidence, args.clearance,
                                       args.buffer, note,
                                       args.exact_buffer if result.exact else None,
                                       result.pieces, result.exact_detail)
    raw = tomllib.loads(text_section)
    settings = _self_collision(path, raw["self_collision"])
    spheres = SphereModel.from_settings(model, settings, path)
    enclosure = check_enclosure(model, spheres)
    certified = all(r.ok for r in enclosure)
    fitted_missed, combined = _judge(model, spheres, settings, samples, ignore)
    existing = _existing(model, path, samples, ignore)
    # the existing (certified) model stays unless the fitted one is certified and better
    keep = existing is not None and not args.replace and (
        not certified or (existing["missed"], existing["false_alarm_rate"])
        <= (fitted_missed, combined))
    write = not (args.dry_run or keep)    # kept: the existing model judges better
    if path.exists():
        text = replace_self_collision(path.read_text(), text_section)
    else:
        text = default_sections(model, _table_height(model, spheres)) + text_section
    elapsed = time.perf_counter() - t0
    if write:
        write_atomically(path, text)
    summary = {"urdf": str(model.urdf.path), "toml": str(path), "written": write,
               "kept_existing": keep, "existing": existing,
               "missed_on_fit_samples": fitted_missed,
               "spheres": spheres.size, "elements": len(judged.fitted),
               "checked_sphere_pairs": len(spheres.pair_i),
               "refinement_rounds": judged.rounds,
               "false_alarm_rate_on_fit_samples": judged.false_alarm_rate,
               "false_alarm_rate_spheres_only_on_fit_samples": result.spheres_only_rate,
               "false_alarm_rate_with_exact_on_fit_samples": combined,
               "ignored_always": [[e.a, e.b] for e in evidence if e.kind == "always"],
               "exact": [{"pair": [e.a, e.b], "collisions": e.collisions,
                          "samples": e.samples,
                          "gjk_iterations_per_check":
                              result.exact_detail[(e.a, e.b)]["gjk_iterations_per_check"]}
                         for e in evidence if e.kind == "exact"],
               "exact_buffer_m": args.exact_buffer,
               "exact_gjk_iterations_per_check": result.exact_cost,
               "convex_pieces": {name: len(p.pieces) for name, p in result.pieces.items()},
               "never_in_samples": [[e.a, e.b] for e in evidence if e.kind == "never"],
               "enclosure_certified": certified,
               "worst_slack_m": max(r.slack for r in enclosure),
               "time_s": {**result.times, "fit": t_total_fit, "total": elapsed}}
    if args.json:
        print_json(summary)
    else:
        if args.dry_run:
            print(text_section, end="")
        print(f"{model.urdf.path}: {spheres.size} spheres on {len(judged.fitted)} collision "
              f"elements, {len(spheres.pair_i)} sphere pairs checked")
        print(f"false alarms on the {n} fitting samples: spheres alone "
              f"{100 * result.spheres_only_rate:.2f} %, with {len(result.exact)} exact pairs "
              f"{100 * combined:.2f} % (target {100 * args.false_alarms:g} %, "
              f"{judged.rounds} refinement rounds)")
        print(f"ignored pairs: {len(summary['ignored_always'])} always in collision; "
              f"{len(summary['never_in_samples'])} never in collision (kept, listed commented)")
        for e in evidence:
            if e.kind == "exact":
                cost = result.exact_detail[(e.a, e.b)]["gjk_iterations_per_check"]
                print(f"exact pair: {e.a} - {e.b}: checked on convex pieces of its geometry "
                      f"(in collision in {e.collisions} of {e.samples} samples; {cost:.2f} GJK "
                      "runs per check)")
        print(f"enclosure {'certified' if certified else 'NOT certified'}; shallowest point "
              f"{-summary['worst_slack_m'] * 1000:.2f} mm inside (worst element)")
        if keep:
            assert existing is not None
            print(f"kept the existing sphere model of {path} ({existing['spheres']} spheres): "
                  f"on the same {n} samples it misses {existing['missed']} collision(s) and "
                  f"rejects {100 * float(existing['false_alarm_rate']):.2f} % falsely, the "
                  f"fitted one {fitted_missed} and {100 * combined:.2f} %; nothing written "
                  "(--replace writes the fitted one)")
        print(f"time: fit {t_total_fit:.1f} s, total {elapsed:.1f} s"
              + (f"; written to {path}" if write else ""))
    return 0 if certified or keep else 1
