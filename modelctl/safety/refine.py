"""Split the spheres of the link pairs that raise the most false alarms (issue 10, part 4).

A false alarm is a configuration the sphere model rejects while the exact geometry of the
checked pairs is apart: a place the operator cannot go. The fitted model
(:class:`~modelctl.safety.fitting.Fitter`) is judged on sampled configurations whose exact
collisions are known (:func:`~modelctl.safety.acm.sample_collisions`); while the rate of
false alarms exceeds the target, the body pair whose sphere overlaps cause most of them
gets one more sphere on every collision element of its two bodies (smaller spheres bulge
less beyond the geometry), within the budget. Every sphere set stays a fitted cover, so
the enclosure (and with it 0 missed collisions) is kept; `modelctl verify-spheres`
certifies the result on fresh samples.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from modelctl.model import RobotModel
from modelctl.safety.acm import PairSamples
from modelctl.safety.fitting import FittedElement, Fitter, link_centres
from modelctl.safety.sampled import sphere_overlaps
from modelctl.safety.settings import SelfCollisionSettings, SphereSpec
from modelctl.safety.spheres import SphereModel, body_names


@dataclass(frozen=True)
class Judged:
    """A fitted model judged on the samples."""

    fitted: tuple[FittedElement, ...]
    spheres: SphereModel
    false_alarm_rate: float
    #: per checked body pair: samples where its spheres overlap
    overlaps: dict[tuple[str, str], int]
    #: per checked body pair: false alarms its spheres take part in
    blame: dict[tuple[str, str], int]
    rounds: int
    #: per checked body pair: the fraction of the samples where its own geometry is apart
    #: in which its spheres overlap (1.0: the spheres cannot tell the pair apart)
    own_false: dict[tuple[str, str], float]


def sphere_model(model: RobotModel, fitted: tuple[FittedElement, ...], clearance: float,
                 buffer: float, ignore: tuple[tuple[str, str], ...],
                 exact: tuple[tuple[str, str], ...] = ()) -> SphereModel:
    """The SphereModel of a fitted set, as the .toml written from it would give (the
    ``exact`` pairs are checked on their geometry, not by spheres)."""
    specs = tuple(SphereSpec(link=f.link, name=f.name, radii=tuple(float(r) for r in f.radii),
                             centres=tuple(tuple(float(v) for v in c)      # type: ignore[misc]
                                           for c in link_centres(model, f)))
                  for f in fitted)
    settings = SelfCollisionSettings(buffer=buffer, clearance=clearance, ignore=ignore,
                                     spheres=specs, exact=exact)
    return SphereModel.from_settings(model, settings, prune=False)


def judge(model: RobotModel, spheres: SphereModel, samples: PairSamples,
          hit: np.ndarray | None = None, exact_rejected: np.ndarray | None = None
          ) -> tuple[float, dict[tuple[str, str], int], dict[tuple[str, str], int],
                     dict[tuple[str, str], float]]:
    """(false-alarm rate, overlaps, false alarms, own false-alarm fraction) per body pair.

    ``hit`` (N,): the samples whose judged geometry collides (default: any pair the
    spheres check); ``exact_rejected`` (N,): the samples the exact pairs reject, which
    count as rejected with the spheres' own."""
    n = len(samples.q)
    over = sphere_overlaps(model, spheres, samples.q)
    column = {pair: k for k, pair in enumerate(samples.pairs)}
    if hit is None:
        checked = [column[pair] for pair in spheres.body_pairs if pair in column]
        hit = samples.hits[:, checked].any(axis=1) if checked else np.zeros(n, dtype=bool)
    overlaps, blame, own = {}, {}, {}
    for code, pair in enumerate(spheres.body_pairs):
        o = over[:, code]
        overlaps[pair] = int(o.sum())
        blame[pair] = int((o & ~hit).sum())
        apart = ~samples.hits[:, column[pair]] if pair in column else np.ones(n, dtype=bool)
        own[pair] = float((o & apart).sum() / max(1, apart.sum()))
    rejected = over.any(axis=1)
    if exact_rejected is not None:
        rejected = rejected | exact_rejected
    return float((rejected & ~hit).mean()), overlaps, blame, own


def refine(model: RobotModel, fitter: Fitter, samples: PairSamples, max_spheres: int,
           buffer: float, ignore: tuple[tuple[str, str], ...], target: float,
           max_rounds: int = 16, exact: tuple[tuple[str, str], ...] = (),
           hit: np.ndarray | None = None, exact_rejected: np.ndarray | None = None
           ) -> Judged:
    """Add spheres where false alarms come from, until the rate is at most ``target``.

    Neither ``ignore`` nor ``exact`` pairs are checked by spheres, so no sphere is spent on
    them; ``hit`` and ``exact_rejected`` as :func:`judge` takes them."""
    minimum: dict[str, int] = {}
    fitted = fitter.choose(max_spheres, minimum=minimum)
    rounds = 0
    frozen: set[tuple[str, str]] = set()
    while True:
        spheres = sphere_model(model, fitted, fitter.clearance, buffer, ignore, exact)
        rate, overlaps, blame, own = judge(model, spheres, samples, hit, exact_rejected)
        if rate <= target or rounds >= max_rounds:
            break
        open_pairs = [p for p in blame if p not in frozen and blame[p] > 0]
        if not open_pairs:
            break
        worst = max(open_pairs, key=lambda p: blame[p])
        trial = dict(minimum)
        for f in fitted:
            if f.link in worst or _body(model, f.link) in worst:
                trial[f.name] = fitter.count(f.name, fitted) + 1
        candidate = fitter.choose(max_spheres, minimum=trial)
        if sum(f.radii.size for f in candidate) > max_spheres or all(
                fitter.count(f.name, candidate) == fitter.count(f.name, fitted)
                for f in fitted):
            frozen.add(worst)       # no room (budget or per-element limit) for this pair
            continue
        minimum, fitted = trial, candidate
        rounds += 1
    return Judged(fitted, spheres, rate, overlaps, blame, rounds, own)


def _body(model: RobotModel, link: str) -> str:
    """The body (joint child link, or the root) a link belongs to."""
    joint = int(model.pin.frames[model.pin.getFrameId(link)].parentJoint)
    return body_names(model)[joint]
