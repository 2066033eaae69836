"""Teleoperation settings beside the URDF: ``robot.urdf`` → ``robot.teleop.toml``.

This reader owns two kinds of section and leaves the rest to the parts that use them:

- ``[smoothing]``: the input smoothing of thesis §7 (``alpha = [...]``, one per joint;
  read by :meth:`modelctl.smoothing.EWMA.from_settings`);
- ``[strategy.<name>]``: one table per command strategy, handed raw to the strategy's
  factory (``strategies.registry.create``), which validates it;
- ``[loop]``, ``[master]``, ``[scene]``: the teleoperation loop's, accepted as raw tables;
- ``[feedback]``: force feedback on the master (read by
  :meth:`modelctl.feedback.settings.FeedbackSettings.from_table`).

Any other top-level section, a section that is not a table, or a ``[strategy]`` entry that
is not a table is one :class:`~modelctl.errors.ConfigError` line naming the file and the fix.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

from modelctl.errors import ConfigError
from modelctl.tomltable import check_sections, read_toml

#: the sections a teleoperation settings file may have
SECTIONS = ("smoothing", "strategy", "loop", "master", "scene", "feedback")
SUFFIX = ".teleop.toml"


def teleop_path_for(urdf: str | Path) -> Path:
    """``robot.urdf`` → ``robot.teleop.toml`` in the same folder."""
    p = Path(urdf)
    return p.with_name(p.stem + SUFFIX)


@dataclass(frozen=True)
class TeleopSettings:
    """The raw, checked sections of a ``.teleop.toml`` (empty tables when absent)."""

    path: Path | None
    smoothing: dict[str, Any] = field(default_factory=dict)
    strategies: dict[str, dict[str, Any]] = field(default_factory=dict)
    loop: dict[str, Any] = field(default_factory=dict)
    master: dict[str, Any] = field(default_factory=dict)
    scene: dict[str, Any] = field(default_factory=dict)
    feedback: dict[str, Any] = field(default_factory=dict)

    @property
    def where(self) -> str:
        """The file name for error messages."""
        return str(self.path) if self.path is not None else "(default teleoperation settings)"

    def strategy(self, name: str) -> dict[str, Any]:
        """The ``[strategy.<name>]`` table (empty: the strategy's defaults)."""
        return self.strategies.get(name, {})


def load_teleop_settings(urdf: str | Path, required: bool = False) -> TeleopSettings:
    """Read the ``.teleop.toml`` beside ``urdf``; empty settings if there is none and it is
    not ``required``."""
    path = teleop_path_for(urdf)
    if not path.exists():
        if required:
            raise ConfigError(f"{path}: no teleoperation settings beside the URDF; copy "
                              "urdf/schunk_5dof.teleop.toml there and edit it")
        return TeleopSettings(path=None)
    raw = read_toml(path)
    check_sections(path, raw, SECTIONS)
    for name in SECTIONS:
        if name in raw and not isinstance(raw[name], dict):
            raise ConfigError(f"{path}: {name} must be a table ([{name}]), "
                              f"got {type(raw[name]).__name__}")
    strategies = raw.get("strategy", {})
    for name, table in strategies.items():
        if not isinstance(table, dict):
            raise ConfigError(f"{path}: strategy.{name} must be a table ([strategy.{name}]) "
                              "of that strategy's parameters")
    return TeleopSettings(path=path, smoothing=dict(raw.get("smoothing", {})),
                          strategies={k: dict(v) for k, v in strategies.items()},
                          loop=dict(raw.get("loop", {})), master=dict(raw.get("master", {})),
                          scene=dict(raw.get("scene", {})),
                          feedback=dict(raw.get("feedback", {})))
