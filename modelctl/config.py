"""Configuration beside the URDF: ``robot.urdf`` is configured by ``robot.toml``.

The file holds what the URDF cannot say: which frame is the tool, which closed-form model
(if any) the URDF should agree with, and, in later issues, the table, the sphere model and
the guard. Every section and key is checked at load; an unknown key, a wrong type or an
impossible value is one :class:`~modelctl.errors.ConfigError` line naming the file, the
key and the fix.
"""

from __future__ import annotations

import math
import tomllib
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

from modelctl.errors import ConfigError

#: Closed-form models a URDF can be cross-validated against, with their parameters (m).
ANALYTIC_KINDS: dict[str, tuple[str, ...]] = {
    "schunk-dh": ("d1", "a2", "a3", "a4", "cutter"),
    "omni-jarillo": ("L1", "L2", "L3", "L4"),
}


def config_path_for(urdf: str | Path) -> Path:
    """The configuration file that belongs to ``urdf``: same folder, same stem, ``.toml``."""
    return Path(urdf).with_suffix(".toml")


@dataclass(frozen=True)
class ModelSection:
    """``[model]``: names of frames in the URDF."""

    tool_frame: str = "tcp"
    #: the lowest-reaching tool point (the wire-cutter tip), if the tool has one
    cutter_frame: str | None = None


@dataclass(frozen=True)
class AnalyticSection:
    """``[analytic]``: the thesis's closed form this URDF must reproduce."""

    kind: str
    params: dict[str, float]


@dataclass(frozen=True)
class RobotConfig:
    path: Path | None
    model: ModelSection = field(default_factory=ModelSection)
    analytic: AnalyticSection | None = None
    #: the safety sections ([limits], [table], [self_collision], [guard]), see
    #: modelctl.safety.settings; None where the file has none
    safety: Any = None


class _Table:
    """A TOML table being read: typed access with errors naming ``file [section] key``."""

    def __init__(self, path: Path, section: str, data: object) -> None:
        if not isinstance(data, dict):
            raise ConfigError(f"{path}: [{section}] must be a table")
        self.path, self.section, self.data = path, section, dict(data)
        self.used: set[str] = set()

    def _where(self, key: str) -> str:
        return f"{self.path}: [{self.section}] {key}"

    def string(self, key: str, default: str | None = None, required: bool = False) -> str | None:
        self.used.add(key)
        if key not in self.data:
            if required:
                raise ConfigError(f"{self._where(key)} is missing; add {key} = \"...\"")
            return default
        value = self.data[key]
        if not isinstance(value, str) or not value:
            raise ConfigError(f"{self._where(key)} = {value!r} must be a non-empty string")
        return value

    def number(self, key: str, positive: bool = False) -> float:
        self.used.add(key)
        if key not in self.data:
            raise ConfigError(f"{self._where(key)} is missing; add {key} = <number in SI units>")
        value = self.data[key]
        if isinstance(value, bool) or not isinstance(value, int | float):
            raise ConfigError(f"{self._where(key)} = {value!r} must be a number (SI units)")
        value = float(value)
        if not math.isfinite(value) or (positive and value <= 0.0):
            need = "a positive finite number" if positive else "a finite number"
            raise ConfigError(f"{self._where(key)} = {value!r} must be {need}")
        return value

    def number_or(self, key: str, default: float, positive: bool = False,
                  minimum: float | None = None) -> float:
        if key not in self.data:
            self.used.add(key)
            return default
        value = self.number(key, positive=positive)
        if minimum is not None and value < minimum:
            raise ConfigError(f"{self._where(key)} = {value!r} must be at least {minimum}")
        return value

    def integer_or(self, key: str, default: int, minimum: int = 0) -> int:
        self.used.add(key)
        if key not in self.data:
            return default
        value = self.data[key]
        if isinstance(value, bool) or not isinstance(value, int) or value < minimum:
            raise ConfigError(f"{self._where(key)} = {value!r} must be a whole number "
                              f">= {minimum}")
        return value

    def boolean(self, key: str, default: bool) -> bool:
        self.used.add(key)
        if key not in self.data:
            return default
        value = self.data[key]
        if not isinstance(value, bool):
            raise ConfigError(f"{self._where(key)} = {value!r} must be true or false")
        return value

    def vector(self, key: str, size: int) -> tuple[float, ...] | None:
        self.used.add(key)
        if key not in self.data:
            return None
        value = self.data[key]
        if (not isinstance(value, list) or len(value) != size
                or not all(isinstance(v, int | float) and not isinstance(v, bool)
                           and math.isfinite(v) for v in value)):
            raise ConfigError(f"{self._where(key)} = {value!r} must be a list of {size} "
                              "finite numbers")
        return tuple(float(v) for v in value)

    def strings(self, key: str) -> tuple[str, ...]:
        self.used.add(key)
        value = self.data.get(key, [])
        if not isinstance(value, list) or not all(isinstance(v, str) and v for v in value):
            raise ConfigError(f"{self._where(key)} = {value!r} must be a list of names")
        return tuple(value)

    def tables(self, key: str) -> list[dict[str, Any]]:
        self.used.add(key)
        value = self.data.get(key, [])
        if not isinstance(value, list) or not all(isinstance(v, dict) for v in value):
            raise ConfigError(f"{self._where(key)} must be an array of tables "
                              f"([[{self.section}.{key}]])")
        return value

    def done(self) -> None:
        extra = sorted(set(self.data) - self.used)
        if extra:
            raise ConfigError(f"{self.path}: [{self.section}] has unknown key(s) {', '.join(extra)}"
                              f"; known: {', '.join(sorted(self.used))}")


def _model_section(path: Path, data: object) -> ModelSection:
    t = _Table(path, "model", data)
    out = ModelSection(tool_frame=t.string("tool_frame", "tcp") or "tcp",
                       cutter_frame=t.string("cutter_frame"))
    t.done()
    return out


def _analytic_section(path: Path, data: object) -> AnalyticSection:
    t = _Table(path, "analytic", data)
    kind = t.string("kind", required=True) or ""
    if kind not in ANALYTIC_KINDS:
        raise ConfigError(f"{path}: [analytic] kind = {kind!r} is unknown; "
                          f"use one of {', '.join(ANALYTIC_KINDS)}")
    params = {name: t.number(name, positive=True) for name in ANALYTIC_KINDS[kind]}
    t.done()
    return AnalyticSection(kind, params)


_SECTIONS = {"model": _model_section, "analytic": _analytic_section}
#: sections read by modelctl.safety.settings
SAFETY_SECTIONS = ("limits", "table", "self_collision", "guard")


def load_config(urdf: str | Path, required: bool = False) -> RobotConfig:
    """Read the configuration beside ``urdf``; defaults if there is none and not ``required``."""
    path = config_path_for(urdf)
    if not path.exists():
        if required:
            raise ConfigError(f"{path}: no configuration beside the URDF; copy "
                              "urdf/schunk_5dof.toml there and edit it")
        return RobotConfig(path=None)
    try:
        with path.open("rb") as fh:
            raw: dict[str, Any] = tomllib.load(fh)
    except tomllib.TOMLDecodeError as exc:
        raise ConfigError(f"{path}: not valid TOML ({exc}); fix the file") from None
    known = (*_SECTIONS, *SAFETY_SECTIONS, "arm")  # [arm]: hardware/powercube/settings.py
    unknown = sorted(set(raw) - set(known))
    if unknown:
        raise ConfigError(f"{path}: unknown section(s) [{'], ['.join(unknown)}]; "
                          f"known: [{'], ['.join(known)}]")
    model = _model_section(path, raw.get("model", {}))
    analytic = _analytic_section(path, raw["analytic"]) if "analytic" in raw else None
    from modelctl.safety.settings import read_safety  # the safety package owns its sections

    safety = read_safety(path, raw, model)
    return RobotConfig(path=path, model=model, analytic=analytic, safety=safety)
