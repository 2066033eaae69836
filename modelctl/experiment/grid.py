"""Sweeps of a simulated study: ``--grid KEY=V1,V2,...`` (repeatable), their Cartesian product.

Each ``--grid`` names one setting and the values it takes; a simulated study is run at
every combination (a *grid point*), with the same participants and the same trial seeds
at every point (common random numbers: the points differ only by the setting, so they are
compared pairwise, participant by participant). Keys:

- ``STRATEGY.PARAM=V,...``: a parameter of ``[strategy.STRATEGY]`` in the teleop settings,
  for that strategy's trials only; numbers, or vectors with ``:`` between components
  (``bpsc.max_speed=0.2,0.315``, ``ppc.gains=1.5:-1:0:-1:-1,2:-1:0:-1:-1``);
- ``alpha=V,...``: the input smoothing α (eq. 7.2), a number in (0, 1] that replaces α of
  every joint smoothed in the settings (α < 1; the others pass through), or a vector
  ``a:b:c:d:e`` (one per joint);
- ``qp=on,off``: the guard's projection of unsafe commands (off: they are rejected);
- ``damper=off,on``: the guard's velocity damper (``[damper]`` beside the URDF,
  :mod:`modelctl.safety.rules.damper`): on, the arm slows down near obstacles;
- ``feedback=off,on``: force feedback on the scripted operator's simulated Omni
  (``[feedback]`` of the teleop settings, :mod:`modelctl.feedback`);
- ``rate=HZ,...``: the loop rate;
- ``skill.FIELD=V,...``: a field of the scripted operator's ``OperatorSkill`` before the
  per-participant variation (``skill.reaction_time=0.2,0.4``);
- ``spread=V,...``: the relative spread of the per-participant variation (default 0.2).

Values are separated by commas; a vector's components by colons. A key may be given once.
Every value is checked when the study is planned (the strategy parameters by building the
strategy), so a typo fails at once with one line, not in the middle of a sweep.
"""

from __future__ import annotations

import itertools
import math
from dataclasses import dataclass, fields
from typing import Any

from modelctl.errors import InputError
from modelctl.operator.skill import OperatorSkill

#: keys that are not ``STRATEGY.PARAM`` or ``skill.FIELD``
PLAIN_KEYS = ("alpha", "damper", "feedback", "qp", "rate", "spread")
_SKILL_FIELDS = {f.name: f.type for f in fields(OperatorSkill)}


@dataclass(frozen=True)
class GridPoint:
    """One combination of the swept settings (an empty point: the settings as shipped)."""

    index: int                                    # 1-based; 0 when there is no grid
    values: tuple[tuple[str, Any], ...] = ()

    @property
    def label(self) -> str:
        """``bpsc.max_speed=0.2 qp=on``; ``shipped settings`` for the empty point."""
        if not self.values:
            return "shipped settings"
        return " ".join(f"{k}={format_value(v)}" for k, v in self.values)

    def get(self, key: str, default: Any = None) -> Any:
        for k, v in self.values:
            if k == key:
                return v
        return default

    def strategy_params(self, strategy: str) -> dict[str, Any]:
        prefix = f"{strategy}."
        return {k[len(prefix):]: v for k, v in self.values if k.startswith(prefix)}

    def skill_changes(self) -> dict[str, Any]:
        return {k[len("skill."):]: v for k, v in self.values if k.startswith("skill.")}


def format_value(value: Any) -> str:
    if isinstance(value, bool):
        return "on" if value else "off"
    if isinstance(value, list | tuple):
        return ":".join(format_value(v) for v in value)
    return f"{value:g}" if isinstance(value, float) else str(value)


def parse_grid(specs: list[str], strategies: tuple[str, ...]) -> list[GridPoint]:
    """The grid points of the ``--grid`` options, in order (the last key varies fastest)."""
    if not specs:
        return [GridPoint(0)]
    axes: list[tuple[str, list[Any]]] = []
    for spec in specs:
        key, sep, text = spec.partition("=")
        key = key.strip()
        if not sep or not key or not text.strip():
            raise InputError(f"--grid {spec!r}: write KEY=V1,V2,... (e.g. "
                             "'bpsc.max_speed=0.2,0.315' or 'qp=on,off')")
        if any(k == key for k, _ in axes):
            raise InputError(f"--grid {key} is given twice: list all its values in one --grid")
        values = [_value(key, v.strip(), strategies) for v in text.split(",")]
        if len(set(map(format_value, values))) != len(values):
            raise InputError(f"--grid {spec!r}: a value is repeated")
        axes.append((key, values))
    return [GridPoint(i, tuple(zip((k for k, _ in axes), combo, strict=True)))
            for i, combo in enumerate(itertools.product(*(v for _, v in axes)), start=1)]


def _on_off(key: str, text: str) -> bool:
    low = text.lower()
    if low in ("on", "true", "yes", "1"):
        return True
    if low in ("off", "false", "no", "0"):
        return False
    raise InputError(f"--grid {key}={text}: give on or off")


def _value(key: str, text: str, strategies: tuple[str, ...]) -> Any:
    if key in ("qp", "damper", "feedback"):
        return _on_off(key, text)
    if key == "rate":
        return _number(key, text, positive=True)
    if key == "spread":
        value = _number(key, text)
        if value < 0:
            raise InputError(f"--grid spread={text}: the spread must be >= 0")
        return value
    if key == "alpha":
        values = _vector(key, text)
        if not all(0.0 < v <= 1.0 for v in values):
            raise InputError(f"--grid alpha={text}: every alpha must be in (0, 1]")
        return values if len(values) > 1 else values[0]
    head, dot, name = key.partition(".")
    if dot and head == "skill":
        if name not in _SKILL_FIELDS:
            raise InputError(f"--grid {key}: OperatorSkill has no field {name!r}; known: "
                             f"{', '.join(_SKILL_FIELDS)}")
        value = _number(key, text, positive=True)
        if name == "attempts":
            if value != int(value):
                raise InputError(f"--grid {key}={text}: give a whole number")
            return int(value)
        return value
    if dot and name:
        if head not in strategies:
            raise InputError(f"--grid {key}: {head!r} is not among --strategies "
                             f"({','.join(strategies)}); add it there or fix the key")
        values = _vector(key, text)
        return values if ":" in text else values[0]
    raise InputError(f"--grid {key}: unknown key; give STRATEGY.PARAM, skill.FIELD or one "
                     f"of {', '.join(PLAIN_KEYS)}")


def _number(key: str, text: str, positive: bool = False) -> float:
    try:
        value = float(text)
    except ValueError:
        raise InputError(f"--grid {key}={text}: {text!r} is not a number") from None
    if not math.isfinite(value) or (positive and value <= 0):
        raise InputError(f"--grid {key}={text}: give a finite number"
                         + (" > 0" if positive else ""))
    return value


def _vector(key: str, text: str) -> list[float]:
    return [_number(key, part) for part in text.split(":")]


def check_point(point: GridPoint, strategies: tuple[str, ...],
                urdf: str | None = None) -> tuple[float, ...] | None:
    """Check the point's settings against the arm (each strategy built with its parameters,
    the smoothing with its α); return the smoothing α per joint (None: as shipped)."""
    from modelctl.model import RobotModel
    from modelctl.resources import ARM_URDF, shipped_urdf
    from modelctl.smoothing import EWMA
    from modelctl.teleop_settings import load_teleop_settings
    from strategies.registry import create

    path = urdf or shipped_urdf(ARM_URDF)
    model = RobotModel.from_urdf(path)
    teleop = load_teleop_settings(model.urdf.path)
    where = f"--grid point {point.index} ({point.label})" if point.index else teleop.where
    for name in strategies:
        params = dict(teleop.strategy(name))
        params.update(point.strategy_params(name))
        create(name, model, params, where)
    alpha = point.get("alpha")
    if alpha is None:
        return None
    if isinstance(alpha, list):
        if len(alpha) != model.nv:
            raise InputError(f"--grid alpha={format_value(alpha)}: give one alpha per joint "
                             f"({model.nv}) or one number")
        values = [float(a) for a in alpha]
    else:
        shipped = EWMA.from_settings(teleop.smoothing, model.nv, teleop.where).alpha
        values = [float(alpha) if a < 1.0 else 1.0 for a in shipped]
    EWMA.from_settings({"alpha": values}, model.nv, where)
    return tuple(values)
