"""The strategy registry: strategies are plugins found through Python entry points.

A distribution declares a strategy in its ``pyproject.toml``::

    [project.entry-points."modelctl.strategies"]
    mystrategy = "mypackage.mymodule:create"

and the loop builds it by name (``[loop] strategy = "mystrategy"`` or the command line):
``create(name, model, params, where)`` loads the entry point and calls the factory
``create(model, params, where) -> Strategy`` with the arm's :class:`~modelctl.model.RobotModel`,
the raw TOML table ``[strategy.<name>]`` of the teleoperation settings and the file name for
error messages. The first line of the factory's docstring is the strategy's description.

Nothing is imported until a strategy is asked for; :func:`available` reads only the
installed metadata. Every failure is one :class:`~modelctl.errors.ConfigError` line: an
unknown name lists the installed ones, a plugin that fails to import or whose factory
raises names the plugin and the package that installed it.
"""

from __future__ import annotations

from collections.abc import Callable, Mapping
from dataclasses import dataclass
from importlib.metadata import EntryPoint, entry_points
from typing import Any

from modelctl.errors import ConfigError, ModelctlError
from modelctl.model import RobotModel
from modelctl.seams import Strategy

#: the entry-point group strategies are registered in
GROUP = "modelctl.strategies"


@dataclass(frozen=True)
class StrategyInfo:
    """One installed strategy: its name, ``module:attr``, package and description."""

    name: str
    target: str
    package: str
    description: str
    #: why it could not be loaded (empty when it loads)
    error: str = ""

    def as_dict(self) -> dict[str, str]:
        return {"name": self.name, "target": self.target, "package": self.package,
                "description": self.description, "error": self.error}


def _package(ep: EntryPoint) -> str:
    dist = getattr(ep, "dist", None)
    if dist is None:
        return "unknown package"
    return f"{dist.metadata['Name']} {dist.version}"


def _entries() -> dict[str, list[EntryPoint]]:
    found: dict[str, list[EntryPoint]] = {}
    for ep in entry_points(group=GROUP):
        same = found.setdefault(ep.name, [])
        if all(e.value != ep.value for e in same):   # an editable install may list one twice
            same.append(ep)
    return found


def _one(name: str, eps: list[EntryPoint]) -> EntryPoint:
    if len(eps) > 1:
        who = "; ".join(f"{e.value} ({_package(e)})" for e in eps)
        raise ConfigError(f"strategy '{name}' is registered by more than one package ({who}); "
                          "uninstall one of them")
    return eps[0]


def available() -> dict[str, str]:
    """Installed strategies: name → ``module:attr`` (sorted by name; nothing imported)."""
    return {name: " | ".join(e.value for e in eps) for name, eps in sorted(_entries().items())}


def _load(name: str, ep: EntryPoint) -> Callable[..., Any]:
    try:
        factory = ep.load()
    except Exception as exc:
        raise ConfigError(f"strategy plugin '{name}' ({ep.value}, from {_package(ep)}) cannot "
                          f"be imported: {type(exc).__name__}: {_line(exc)}; fix or reinstall "
                          "that package") from None
    if not callable(factory):
        raise ConfigError(f"strategy plugin '{name}' ({ep.value}, from {_package(ep)}) is not "
                          "a factory (a callable (model, params, where) -> Strategy)")
    return factory


def _line(exc: BaseException) -> str:
    text = str(exc).strip()
    return text.splitlines()[0] if text else "(no message)"


def describe(factory: Callable[..., Any]) -> str:
    doc = (getattr(factory, "__doc__", None) or "").strip()
    return doc.splitlines()[0].strip() if doc else "(no description)"


def info() -> list[StrategyInfo]:
    """Every installed strategy with its description (imports each plugin; a plugin that
    fails to import is listed with the reason instead of raising)."""
    out = []
    for name, eps in sorted(_entries().items()):
        for ep in eps:
            try:
                text, error = describe(_load(name, ep)), ""
            except ModelctlError as exc:
                text, error = "", str(exc)
            out.append(StrategyInfo(name, ep.value, _package(ep), text, error))
    return out


def create(name: str, model: RobotModel, params: Mapping[str, Any] | None = None,
           where: str = "settings") -> Strategy:
    """Build strategy ``name`` for ``model`` from its ``[strategy.<name>]`` table."""
    entries = _entries()
    if name not in entries:
        known = ", ".join(sorted(entries)) or "none"
        raise ConfigError(f"unknown strategy '{name}'; installed: {known} (see 'modelctl "
                          "strategies'; a plugin registers in the entry-point group "
                          f"{GROUP})")
    ep = _one(name, entries[name])
    factory = _load(name, ep)
    try:
        strategy = factory(model, dict(params or {}), where)
    except ModelctlError:
        raise                       # a bad parameter: already one line naming file and key
    except Exception as exc:
        raise ConfigError(f"strategy plugin '{name}' ({ep.value}, from {_package(ep)}) failed "
                          f"to build: {type(exc).__name__}: {_line(exc)}") from None
    if not isinstance(strategy, Strategy):
        raise ConfigError(f"strategy plugin '{name}' ({ep.value}, from {_package(ep)}) returned "
                          f"a {type(strategy).__name__}, not a Strategy (name, engage, command)")
    return strategy
