"""Configuration beside the URDF: ``robot.urdf`` is configured by ``robot.toml``.

The file holds what the URDF cannot say: which frame is the tool, which closed-form model
(if any) the URDF should agree with, and, in later issues, the table, the sphere model and
the guard. Every section and key is checked at load; an unknown key, a wrong type or an
impossible value is one :class:`~modelctl.errors.ConfigError` line naming the file, the
key and the fix.
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

from modelctl.errors import ConfigError
from modelctl.safety.settings import SAFETY_SECTIONS, read_safety
from modelctl.tomltable import Table, check_sections, read_toml

#: the typed table reader under its former name (other modules import it from here)
_Table = Table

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
    """``[model]``: names of frames in the URDF, and joints held at a fixed value."""

    #: the tool frame; None: the last link of the chain (RobotModel.end_link)
    tool_frame: str | None = None
    #: the lowest-reaching tool point (the wire-cutter tip), if the tool has one
    cutter_frame: str | None = None
    #: joints locked at a value (rad or m), e.g. gripper fingers: they leave q
    lock: dict[str, float] = field(default_factory=dict)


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
    #: the raw ``[arm]`` table (module ids, init string, joint map), checked by
    #: ``hardware.powercube.settings.read_arm_settings``; None where the file has none
    arm: Any = None


def _model_section(path: Path, data: object) -> ModelSection:
    t = Table(path, "model", data)
    t.used.add("lock")
    lock_raw = t.data.get("lock", {})
    if not isinstance(lock_raw, dict) or not all(
            isinstance(v, int | float) and not isinstance(v, bool) for v in lock_raw.values()):
        raise ConfigError(f"{path}: [model] lock = {lock_raw!r} must be a table of joint "
                          "values, e.g. lock = {{ finger_joint = 0.0 }} (rad or m)")
    out = ModelSection(tool_frame=t.string("tool_frame"), cutter_frame=t.string("cutter_frame"),
                       lock={str(k): float(v) for k, v in lock_raw.items()})
    t.done()
    return out


def _analytic_section(path: Path, data: object) -> AnalyticSection:
    t = Table(path, "analytic", data)
    kind = t.string("kind", required=True) or ""
    if kind not in ANALYTIC_KINDS:
        raise ConfigError(f"{path}: [analytic] kind = {kind!r} is unknown; "
                          f"use one of {', '.join(ANALYTIC_KINDS)}")
    params = {name: t.number(name, positive=True) for name in ANALYTIC_KINDS[kind]}
    t.done()
    return AnalyticSection(kind, params)


#: A reader of one group of sections: (file, the whole parsed file, its [model]) -> the
#: value stored on RobotConfig under the group's attribute.
SectionReader = Callable[[Path, dict[str, Any], ModelSection], Any]


@dataclass(frozen=True)
class SectionGroup:
    """Sections a configuration file may hold, read by one reader into one attribute."""

    sections: tuple[str, ...]
    attribute: str
    read: SectionReader


def _analytic_group(path: Path, raw: dict[str, Any], model: ModelSection) -> Any:
    return _analytic_section(path, raw["analytic"]) if "analytic" in raw else None


def _arm_group(path: Path, raw: dict[str, Any], model: ModelSection) -> Any:
    # the driver's settings read and validate it (hardware/powercube/settings.py): the
    # model-based path does not depend on the hardware package
    return raw.get("arm")


#: Every section a configuration may hold, grouped by who reads it. To add one, append a
#: SectionGroup (and a field of that name to RobotConfig); its reader may import anything
#: but this module. Unknown sections are rejected with the list of these.
SECTION_GROUPS: list[SectionGroup] = [
    SectionGroup(("analytic",), "analytic", _analytic_group),
    SectionGroup(SAFETY_SECTIONS, "safety", read_safety),
    SectionGroup(("arm",), "arm", _arm_group),
]


def known_sections() -> tuple[str, ...]:
    return ("model", *(s for g in SECTION_GROUPS for s in g.sections))


def load_config(urdf: str | Path, required: bool = False) -> RobotConfig:
    """Read the configuration beside ``urdf``; defaults if there is none and not ``required``."""
    path = config_path_for(urdf)
    if not path.exists():
        if required:
            raise ConfigError(f"{path}: no configuration beside the URDF; run "
                              f"'modelctl spheres fit --urdf {Path(urdf)}' to create one, or "
                              "copy urdf/schunk_5dof.toml there and edit it")
        return RobotConfig(path=None)
    raw = read_toml(path)
    check_sections(path, raw, known_sections())
    model = _model_section(path, raw.get("model", {}))
    values = {g.attribute: g.read(path, raw, model) for g in SECTION_GROUPS}
    return RobotConfig(path=path, model=model, **values)
