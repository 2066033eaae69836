"""The ``[arm]`` section of the ``.toml`` beside the URDF: how to reach the PowerCube arm.

::

    [arm]
    init = "ESD:2,1000"          # vendor init string (protocol reference §7)
    joint_ids = [1, 2, 3, 4, 5]  # module id of each model joint, in model order
    gripper_id = 6               # or omit for no gripper
    rate_hz = 100.0
    signs = [1, 1, 1, 1, 1]      # module = sign · (q − offset), per joint (issue 13)
    offsets = [0.0, 0.0, 0.0, 0.0, 0.0]
    directions_checked = "2026-12-15"   # written by `modelctl arm check-directions`

Every key is optional; the defaults are the thesis's arm with the identity map (right for
the simulated arm). Errors are one line naming the file, the section, the key and the fix
(:class:`~.errors.SettingsError`). :func:`read_joint_map` is what an independent bus
monitor needs. :func:`write_signs` rewrites the file atomically (temporary file + rename),
changing only the lines it owns and keeping every comment.
"""

from __future__ import annotations

import math
import os
import re
import tempfile
import tomllib
from dataclasses import dataclass
from pathlib import Path
from typing import TYPE_CHECKING, Any

from ..jointmap import JointMap
from .errors import PowerCubeError

if TYPE_CHECKING:
    from .arm import ArmConfig

SECTION = "arm"
_KEYS = ("init", "joint_ids", "gripper_id", "rate_hz", "signs", "offsets",
         "directions_checked")


class SettingsError(PowerCubeError, ValueError):
    """The ``[arm]`` section is malformed (one line: file, key, fix)."""


@dataclass(frozen=True)
class ArmSettings:
    """What the ``[arm]`` section says (see the module docstring)."""

    init: str = "ESD:2,1000"
    joint_ids: tuple[int, ...] = (1, 2, 3, 4, 5)
    gripper_id: int | None = 6
    rate_hz: float = 100.0
    joint_map: JointMap | None = None
    directions_checked: str | None = None
    path: Path | None = None

    @property
    def map(self) -> JointMap:
        return self.joint_map or JointMap.identity(len(self.joint_ids))

    def arm_config(self, lower: Any, upper: Any, velocity: Any, **kwargs: Any) -> ArmConfig:
        """The :class:`~.arm.ArmConfig` of these settings with the model's limits (plain
        arrays, model coordinates) as host limits; ``kwargs`` set any other field."""
        from .arm import ArmConfig

        fields = {"init": self.init, "joint_ids": self.joint_ids, "gripper_id": self.gripper_id,
                  "rate_hz": self.rate_hz, "joint_map": self.map, **kwargs}
        return ArmConfig.from_model_limits(lower, upper, velocity, **fields)


def toml_beside(urdf: str | Path) -> Path:
    """The configuration file of ``urdf``: same name, ``.toml``."""
    return Path(urdf).with_suffix(".toml")


def read_arm_settings(path: str | Path) -> ArmSettings:
    """Read and validate the ``[arm]`` section of ``path`` (a ``.toml``; a missing file or
    section gives the defaults)."""
    path = Path(path)
    if not path.exists():
        return ArmSettings(path=None)
    try:
        with path.open("rb") as fh:
            raw = tomllib.load(fh)
    except tomllib.TOMLDecodeError as exc:
        raise SettingsError(f"{path}: not valid TOML ({exc}); fix the file") from None
    sec = raw.get(SECTION, {})
    if not isinstance(sec, dict):
        raise SettingsError(f"{path}: [{SECTION}] must be a table")
    return parse_arm_section(sec, path)


def parse_arm_section(sec: dict[str, Any], path: Path | None = None) -> ArmSettings:
    """Validate an already parsed ``[arm]`` table."""
    where = f"{path or '<arm settings>'}: [{SECTION}]"
    extra = sorted(set(sec) - set(_KEYS))
    if extra:
        raise SettingsError(f"{where} has unknown key(s) {', '.join(extra)}; known: "
                            f"{', '.join(_KEYS)}")
    d = ArmSettings()

    def ids(key: str, value: Any) -> tuple[int, ...]:
        if not isinstance(value, list) or not value or not all(
                isinstance(v, int) and not isinstance(v, bool) and 1 <= v <= 31 for v in value):
            raise SettingsError(f"{where} {key} = {value!r}: give a list of module ids 1…31, "
                                "e.g. [1, 2, 3, 4, 5]")
        if len(set(value)) != len(value):
            raise SettingsError(f"{where} {key} = {value!r} contains duplicates")
        return tuple(value)

    init = sec.get("init", d.init)
    if not isinstance(init, str) or not init:
        raise SettingsError(f"{where} init = {init!r}: give a vendor init string such as "
                            "\"ESD:2,1000\" or \"SOCKETCAN:can0,1000\"")
    joint_ids = ids("joint_ids", sec["joint_ids"]) if "joint_ids" in sec else d.joint_ids
    gripper = sec.get("gripper_id", d.gripper_id)
    if gripper is not None and (not isinstance(gripper, int) or isinstance(gripper, bool)
                                or not 1 <= gripper <= 31):
        raise SettingsError(f"{where} gripper_id = {gripper!r}: give a module id 1…31 or "
                            "remove the key")
    if gripper in joint_ids:
        raise SettingsError(f"{where} gripper_id = {gripper} is also in joint_ids")
    rate = sec.get("rate_hz", d.rate_hz)
    if isinstance(rate, bool) or not isinstance(rate, int | float) or not (
            math.isfinite(rate) and 0 < rate <= 1000):
        raise SettingsError(f"{where} rate_hz = {rate!r}: give a rate in Hz, 0 < rate ≤ 1000")
    n = len(joint_ids)
    signs = sec.get("signs", [1] * n)
    offsets = sec.get("offsets", [0.0] * n)
    for key, value in (("signs", signs), ("offsets", offsets)):
        if not isinstance(value, list) or len(value) != n:
            raise SettingsError(f"{where} {key} = {value!r}: give one value per joint "
                                f"({n}, as in joint_ids)")
    try:
        jmap = JointMap(signs, [float(o) if isinstance(o, int | float) and not isinstance(
            o, bool) else o for o in offsets])
    except ValueError as exc:
        raise SettingsError(f"{where}: {exc}; fix signs/offsets") from None
    checked = sec.get("directions_checked")
    if checked is not None and not isinstance(checked, str):
        raise SettingsError(f"{where} directions_checked = {checked!r}: a date string, "
                            "written by `modelctl arm check-directions`")
    return ArmSettings(init=init, joint_ids=joint_ids, gripper_id=gripper, rate_hz=float(rate),
                       joint_map=jmap, directions_checked=checked, path=path)


def read_joint_map(path: str | Path) -> JointMap:
    """The joint map of the ``.toml`` at ``path`` (for a bus monitor decoding module
    positions: ``read_joint_map(p).to_model(module_positions)``)."""
    return read_arm_settings(path).map


_ARRAY_LINE = r"^(?P<key>{key})\s*=\s*[^#\n]*(?P<comment>#.*)?$"


def write_signs(path: str | Path, signs: tuple[int, ...], checked: str) -> None:
    """Write ``signs`` and ``directions_checked = checked`` into the ``[arm]`` section of
    ``path``, atomically (a temporary file in the same folder, then rename). Only those two
    lines change (a trailing comment on them is kept); the section is appended when missing.
    """
    path = Path(path)
    text = path.read_text(encoding="utf-8") if path.exists() else ""
    lines = text.splitlines(keepends=True)
    start = next((i for i, ln in enumerate(lines) if re.match(r"^\[arm\]\s*(#.*)?$",
                                                               ln.strip())), None)
    values = {"signs": "[" + ", ".join(str(int(s)) for s in signs) + "]",
              "directions_checked": f'"{checked}"'}
    if start is None:
        if lines and not lines[-1].endswith("\n"):
            lines[-1] += "\n"
        lines += ["\n", "# The PowerCube arm (hardware/powercube/settings.py).\n", "[arm]\n"]
        lines += [f"{k} = {v}\n" for k, v in values.items()]
    else:
        end = next((i for i in range(start + 1, len(lines))
                    if re.match(r"^\s*\[", lines[i])), len(lines))
        for key, value in values.items():
            pattern = re.compile(_ARRAY_LINE.format(key=key))
            for i in range(start + 1, end):
                m = pattern.match(lines[i].rstrip("\n"))
                if m:
                    comment = f"  {m.group('comment')}" if m.group("comment") else ""
                    lines[i] = f"{key} = {value}{comment}\n"
                    break
            else:
                at = end
                while at > start + 1 and not lines[at - 1].strip():
                    at -= 1
                lines.insert(at, f"{key} = {value}\n")
                end += 1
    new = "".join(lines)
    parse_arm_section(tomllib.loads(new).get(SECTION, {}), path)  # never write a bad file
    fd, tmp = tempfile.mkstemp(dir=path.parent, prefix=f".{path.name}.", suffix=".tmp")
    try:
        with os.fdopen(fd, "w", encoding="utf-8") as fh:
            fh.write(new)
        os.replace(tmp, path)
    except BaseException:
        Path(tmp).unlink(missing_ok=True)
        raise
