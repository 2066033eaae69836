"""Reading a strategy's ``[strategy.<name>]`` table: typed values with one-line errors."""

from __future__ import annotations

from collections.abc import Mapping
from pathlib import Path
from typing import Any

import numpy as np

from modelctl.config import _Table
from modelctl.errors import ConfigError, InputError
from modelctl.model import RobotModel


def table(name: str, params: Mapping[str, Any], where: str) -> _Table:
    """The raw TOML table of strategy ``name`` as a typed reader (errors name ``where``)."""
    return _Table(Path(where), f"strategy.{name}", dict(params))


def gains(t: _Table, model: RobotModel, default: tuple[float, ...]) -> np.ndarray:
    """``gains = [k1 .. kn]``: the diagonal of K (eq. 6.2), one per arm joint."""
    if model.nv != len(default):
        raise ConfigError(f"{t.path}: [{t.section}] maps the Omni (eq. 6.3) onto a "
                          f"{len(default)}-joint arm; '{model.name}' has {model.nv} joints; "
                          "use a strategy written for this arm")
    value = t.vector("gains", model.nv)
    return np.array(default if value is None else value, dtype=float)


def check_master(joints: np.ndarray, need: int, strategy: str) -> None:
    if joints.shape[0] < need:
        raise ConfigError(f"strategy {strategy} needs a master with at least {need} joints "
                          f"(the Phantom Omni), got {joints.shape[0]}; use another strategy")


def check_engage(master: Any, slave: Any, need: int, strategy: str) -> None:
    """What engaging needs: a master of ``need`` joints or more, finite readings of them and
    a finite arm configuration (``slave.q_sent``); InputError otherwise."""
    check_master(master.joints, need, strategy)
    if not (np.all(np.isfinite(master.joints[:need])) and np.all(np.isfinite(slave.q_sent))):
        raise InputError(f"strategy {strategy} cannot engage on a non-finite master "
                         "reading or arm configuration; check the master and the arm")


def limits(model: RobotModel) -> tuple[np.ndarray, np.ndarray]:
    """The model's joint limits with infinite ones (continuous joints) left infinite."""
    return np.array(model.lower, dtype=float), np.array(model.upper, dtype=float)
