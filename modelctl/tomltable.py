"""A TOML table being read: typed access with one-line errors naming ``file [section] key``.

Every reader of a configuration section (:mod:`modelctl.config`, :mod:`modelctl.safety.settings`,
...) wraps its table in a :class:`Table`, asks for each key with the type it needs, and
calls :meth:`Table.done` to reject keys nobody asked for.
"""

from __future__ import annotations

import math
import tomllib
from pathlib import Path
from typing import Any

from modelctl.errors import ConfigError


class Table:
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

    def choice_or(self, key: str, default: str, choices: tuple[str, ...]) -> str:
        """A string that must be one of ``choices`` (``default`` when absent)."""
        value = self.string(key, default)
        if value not in choices:
            raise ConfigError(f"{self._where(key)} = {value!r} must be one of "
                              f"{', '.join(repr(c) for c in choices)}")
        return str(value)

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


def read_toml(path: Path) -> dict[str, Any]:
    """The parsed TOML file at ``path``; a syntax error or an unreadable file is one
    :class:`ConfigError` line naming the file."""
    try:
        with path.open("rb") as fh:
            return tomllib.load(fh)
    except tomllib.TOMLDecodeError as exc:
        raise ConfigError(f"{path}: not valid TOML ({exc}); fix the file") from None
    except OSError as exc:
        raise ConfigError(f"{path}: cannot be read ({exc.strerror}); check the file") from None


def check_sections(path: Path, raw: dict[str, Any], known: tuple[str, ...] | list[str],
                   shown: str | None = None) -> None:
    """Unknown top-level sections of ``raw`` are one :class:`ConfigError` line."""
    unknown = sorted(set(raw) - set(known))
    if unknown:
        listed = shown or f"[{'], ['.join(known)}]"
        raise ConfigError(f"{path}: unknown section(s) [{'], ['.join(unknown)}]; "
                          f"known: {listed}")

