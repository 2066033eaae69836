"""The identity of a simulated study: everything that determines its trials.

A journal (:mod:`modelctl.experiment.journal`) records it when a study starts, and resuming
is refused unless the study being run has the same identity; otherwise the finished trials
of one study would be mixed into another. The identity is a JSON object of:

- the arguments that shape the plan: ``participants``, ``strategies``, ``seed``, ``grid``
  (the settings of each grid point), ``duration``, ``urdf``, ``scene``, ``runs``;
- ``settings``: the SHA-256 of each file the trials read their settings from: the URDF and
  every file beside it named ``<stem>.*`` (its ``.toml``, ``.teleop.toml``,
  ``.scene.toml``), and the ``--scene`` file; an edited settings file is another study;
- ``modelctl``: the version of modelctl;
- ``trials`` and ``specs``: the number of planned trials and the SHA-256 of all their specs
  (:func:`spec_digest`, in plan order), which covers what the arguments do not show.

Where and how the trials run (``--workers``, ``--ray``, ``--quiet``) is not part of it: it
changes no trial.
"""

from __future__ import annotations

import dataclasses
import glob
import hashlib
import json
from collections.abc import Sequence
from pathlib import Path
from typing import Any

from modelctl.experiment.grid import GridPoint
from modelctl.experiment.simulate import TrialSpec

#: the identity's keys that are command-line arguments, and their option
OPTIONS: tuple[tuple[str, str], ...] = (
    ("participants", "--participants"), ("strategies", "--strategies"), ("seed", "--seed"),
    ("grid", "--grid"), ("duration", "--duration"), ("urdf", "--urdf"),
    ("scene", "--scene"), ("runs", "--runs"),
)


def _plain(value: Any) -> Any:
    if hasattr(value, "tolist"):                    # numpy scalars and arrays
        return value.tolist()
    if isinstance(value, Path):
        return str(value)
    raise TypeError(f"cannot put {type(value).__name__} into a trial's identity")


def spec_digest(spec: TrialSpec) -> str:
    """SHA-256 (hex) of the spec's fields as canonical JSON: equal specs, equal digests."""
    text = json.dumps(dataclasses.asdict(spec), sort_keys=True, separators=(",", ":"),
                      default=_plain)
    return hashlib.sha256(text.encode("utf-8")).hexdigest()


def _file_digest(path: Path) -> str:
    h = hashlib.sha256()
    with path.open("rb") as fh:
        for block in iter(lambda: fh.read(1 << 20), b""):
            h.update(block)
    return h.hexdigest()


def settings_files(urdf: str | None, scene: str | None) -> dict[str, str]:
    """File name → SHA-256 of the URDF, the files ``<stem>.*`` beside it, and the scene."""
    from modelctl.resources import ARM_URDF, shipped_urdf

    path = Path(urdf) if urdf else shipped_urdf(ARM_URDF)
    files = {p.name: p for p in path.parent.glob(f"{glob.escape(path.stem)}.*") if p.is_file()}
    out = {name: _file_digest(p) for name, p in sorted(files.items())}
    if scene is not None and Path(scene).is_file():
        out[f"--scene {scene}"] = _file_digest(Path(scene))
    return out


def study_identity(specs: Sequence[TrialSpec], *, participants: int,
                   strategies: Sequence[str], seed: int, points: Sequence[GridPoint],
                   duration: float, urdf: str | None = None, scene: str | None = None,
                   runs: str | None = None) -> dict[str, Any]:
    """The identity of the study whose planned trials are ``specs`` (module docstring)."""
    from modelctl import __version__

    every = hashlib.sha256()
    for spec in specs:
        every.update(spec_digest(spec).encode("ascii"))
    return {
        "participants": int(participants), "strategies": list(strategies), "seed": int(seed),
        "grid": [p.label for p in points if p.index], "duration": float(duration),
        "urdf": urdf, "scene": scene, "runs": runs,
        "settings": settings_files(urdf, scene), "modelctl": __version__,
        "trials": len(specs), "specs": every.hexdigest(),
    }


def _shown(key: str, value: Any) -> str:
    if value is None or value == []:
        return "not given"
    if key == "strategies":
        return ",".join(value)
    if key == "grid":
        return " | ".join(value)
    if key == "duration":
        return f"{value:g}"
    return str(value)


def differences(recorded: dict[str, Any], current: dict[str, Any]) -> list[str]:
    """What differs between a recorded identity and the current one, one phrase each
    (empty when they are the same study)."""
    found: list[str] = []
    for key, option in OPTIONS:
        if recorded.get(key) != current.get(key):
            found.append(f"{option} {_shown(key, recorded.get(key))} there, "
                         f"{_shown(key, current.get(key))} here")
    old, new = recorded.get("settings") or {}, current.get("settings") or {}
    for name in sorted(set(old) | set(new)):
        if name not in new:
            found.append(f"{name} is gone")
        elif name not in old:
            found.append(f"{name} is new")
        elif old[name] != new[name]:
            found.append(f"{name} has changed")
    if recorded.get("modelctl") != current.get("modelctl"):
        found.append(f"modelctl {recorded.get('modelctl')} there, {current.get('modelctl')} "
                     "here")
    if not found and (recorded.get("trials"), recorded.get("specs")) != (
            current.get("trials"), current.get("specs")):
        found.append("the planned trials differ")
    return found
