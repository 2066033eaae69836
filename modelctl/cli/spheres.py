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

Which link pairs are not checked by spheres (issue 12):

- ``ignore``: only pairs in collision in *every* sample (MoveIt's "always"): no
  configuration of the arm separates them, so checking them would refuse every command;
- ``exact``: pairs the spheres cannot tell apart (their spheres overlap in at least
  ``--unresolvable`` of the samples where their geometry is apart), whether their geometry
  collides in some samples or in none: "never in N samples" is evidence, not proof, and
  the exact check of a pair that stays apart costs only its convex-hull stage
  (:mod:`modelctl.safety.rules.exact_pairs`). The guard checks them on the collision
  geometry with coal, so no pair that can collide goes unprotected; refinement then spends
  no spheres on them.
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
    from modelctl.safety.spheres import SphereModel

#: default of ``--unresolvable``. Measured (docs/performance.md, "Sphere fitting"): at 0.5
#: the UR5 has 3 exact pairs and 28 % false alarms, the Panda 1 and 41 %; at 0.2, 4 and
#: 6.8 %, 3 and 20 %, for a guard check of about 0.4 ms and 0.17 ms per call
UNRESOLVABLE = 0.2


def _nonnegative(text: str) -> float:
    try:
        value = float(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f"'{text}' is not a number") from None
    if not math.isfinite(value) or value < 0:
        raise argparse.ArgumentTypeError(f"{text} must be a finite number >= 0 (m)")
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
                   help="split spheres of the worst pairs until at most this fraction of the "
                   "samples are false alarms, within the budget (default 0.03)")
    f.add_argument("--unresolvable", type=_fraction, default=UNRESOLVABLE, metavar="F",
                   help="check on its exact geometry (coal), not by spheres, a link pair whose "
                   "spheres overlap in at least this fraction of the samples where its "
                   f"geometry is apart (default {UNRESOLVABLE}; lower: fewer false alarms, "
                   "a slower guard)")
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


def _judge(model: RobotModel, spheres: SphereModel, exact: tuple[tuple[str, str], ...],
           exact_buffer: float, samples: PairSamples,
           always: tuple[tuple[str, str], ...]) -> tuple[int, float]:
    """(missed collisions, false-alarm rate) of spheres and exact pairs together on the
    fitting samples, judged on every sampled pair but the ``always`` colliding ones."""
    import numpy as np

    from modelctl.kinematics.chain import Chain
    from modelctl.safety.rules import ExactPairs

    margin, _ = spheres.batch_min(Chain.from_model(model), samples.q, pairs=False)
    rejected = margin < 0.0
    if exact:
        rejected |= ExactPairs(model, exact, exact_buffer).batch_margin(samples.q) < 0.0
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
        missed, rate = _judge(model, spheres, settings.exact, settings.exact_distance,
                              samples, always)
    except (ModelctlError, tomllib.TOMLDecodeError, ValueError):
        return None                  # unreadable: the fitted model replaces it
    if not certified:
        return None
    return {"spheres": spheres.size, "missed": missed, "false_alarm_rate": rate}


def run_fit(args: argparse.Namespace) -> int:
    from modelctl.config import config_path_for
    from modelctl.safety.acm import PairEvidence, classify, sample_collisions
    from modelctl.safety.enclosure import check_enclosure
    from modelctl.safety.fitting import SPACING, Fitter
    from modelctl.safety.refine import refine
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
    fitter = Fitter(model, args.clearance)
    t_fit = time.perf_counter() - t0
    samples = sample_collisions(model, args.samples, args.seed)
    evidence = list(classify(samples))
    n = args.samples
    ignore = tuple((e.a, e.b) for e in evidence if e.kind == "always")
    judged = refine(model, fitter, samples, args.max_spheres, args.buffer, ignore,
                    args.false_alarms)
    # a pair whose spheres overlap in most samples where its geometry is apart would make
    # the guard refuse most commands: the spheres cannot tell it apart, so it is checked on
    # its exact geometry instead (module docstring), and the spheres are refined without it
    blocked = {pair for pair, frac in judged.own_false.items() if frac >= args.unresolvable}
    own_false = dict(judged.own_false)
    for k, e in enumerate(evidence):
        if (e.a, e.b) in blocked:
            evidence[k] = PairEvidence(e.a, e.b, "exact", e.collisions, e.samples)
    exact = tuple((e.a, e.b) for e in evidence if e.kind == "exact")
    if exact:
        judged = refine(model, fitter, samples, args.max_spheres, args.buffer, ignore,
                        args.false_alarms, exact=exact)
    t_total_fit = time.perf_counter() - t0
    note = (f"(clearance {args.clearance} m, budget {args.max_spheres}, spacing {SPACING} m, "
            f"{n} samples, seed {args.seed}; false alarms on those samples "
            f"{100 * judged.false_alarm_rate:.2f} %)")
    text_section = self_collision_text(model, judged.fitted, evidence, args.clearance,
                                       args.buffer, note)
    raw = tomllib.loads(text_section)
    spheres = SphereModel.from_settings(model, _self_collision(path, raw["self_collision"]),
                                        path)
    enclosure = check_enclosure(model, spheres)
    certified = all(r.ok for r in enclosure)
    fitted_missed, combined = _judge(model, spheres, exact, args.buffer, samples, ignore)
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
               "false_alarm_rate_with_exact_on_fit_samples": combined,
               "ignored_always": [[e.a, e.b] for e in evidence if e.kind == "always"],
               "exact": [{"pair": [e.a, e.b], "collisions": e.collisions,
                          "samples": e.samples,
                          "sphere_overlap_where_apart": own_false.get((e.a, e.b))}
                         for e in evidence if e.kind == "exact"],
               "exact_buffer_m": args.buffer,
               "never_in_samples": [[e.a, e.b] for e in evidence if e.kind == "never"],
               "enclosure_certified": certified,
               "worst_slack_m": max(r.slack for r in enclosure),
               "time_s": {"candidates": t_fit, "fit": t_total_fit, "total": elapsed}}
    if args.json:
        print_json(summary)
    else:
        if args.dry_run:
            print(text_section, end="")
        print(f"{model.urdf.path}: {spheres.size} spheres on {len(judged.fitted)} collision "
              f"elements, {len(spheres.pair_i)} sphere pairs checked")
        print(f"false alarms on the {n} fitting samples: {100 * judged.false_alarm_rate:.2f} % "
              f"(target {100 * args.false_alarms:g} %, {judged.rounds} refinement rounds)")
        print(f"false alarms of spheres and exact pairs together on those samples: "
              f"{100 * combined:.2f} %")
        print(f"ignored pairs: {len(summary['ignored_always'])} always in collision; "
              f"{len(summary['never_in_samples'])} never in collision (kept, listed commented)")
        for e in evidence:
            if e.kind == "exact":
                print(f"exact pair: {e.a} - {e.b}: the spheres cannot tell it apart, checked on "
                      f"its geometry (in collision in {e.collisions} of {e.samples} samples)")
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
