"""``open_master(spec, clock=…)``: the master named on the command line (``--master``).

Kinds: ``omni`` (the Phantom Omni through OpenHaptics; ``omni:NAME`` picks the OpenHaptics
device name), ``sim`` (the simulated Omni, at the inkwell pose), ``replay:FILE`` (a recorded
CSV trajectory). A caller can add kinds without editing this module:
``open_master(spec, clock=c, extra_kinds={"scripted": make_scripted})``, where a constructor
is called as ``make(arg, clock=clock, **options)`` with ``arg`` the text after the first
``:`` (None without one) and returns a :class:`modelctl.seams.Master`; an extra kind of the
same name replaces a built-in one. ``options`` are passed to the constructor (``elbow=`` for
the Omni, ``realistic=``/``seed=`` for the simulation, ``loop=`` for replay). Errors are one
line (:class:`~hardware.masters.errors.MasterInputError`).
"""

from __future__ import annotations

import inspect
from collections.abc import Callable, Mapping
from typing import Any

from modelctl.seams import Clock, Master

from .errors import MasterInputError
from .omni import OmniMaster
from .replay import ReplayMaster
from .sim_omni import SimOmni

#: a master constructor: ``make(arg, *, clock, **options) -> Master``
MasterConstructor = Callable[..., Master]


def _check_options(kind: str, cls: type, options: Mapping[str, Any], taken: set[str]) -> None:
    allowed = [n for n, p in inspect.signature(cls).parameters.items()
               if p.kind is inspect.Parameter.KEYWORD_ONLY and n not in taken]
    unknown = sorted(set(options) - set(allowed))
    if unknown:
        raise MasterInputError(
            f"master {kind!r} does not take the option(s) {', '.join(unknown)}; it takes "
            f"{', '.join(allowed) or 'none'}")


def _omni(arg: str | None, *, clock: Clock, **options: Any) -> Master:
    _check_options("omni", OmniMaster, options, {"device_name"} if arg else set())
    if arg:
        options["device_name"] = arg
    return OmniMaster(clock, **options)


def _sim(arg: str | None, *, clock: Clock, **options: Any) -> Master:
    if arg is not None:
        raise MasterInputError(f"master 'sim' takes no argument, got 'sim:{arg}'; write 'sim'")
    _check_options("sim", SimOmni, options, set())
    return SimOmni(clock, **options)


def _replay(arg: str | None, *, clock: Clock, **options: Any) -> Master:
    if not arg:
        raise MasterInputError(
            "master 'replay' needs a file: write 'replay:FILE' (a CSV with the columns "
            "time,j1,…,j6,buttons)")
    _check_options("replay", ReplayMaster, options, {"clock"})
    return ReplayMaster(arg, clock=clock, **options)


#: the built-in kinds
BUILTIN_KINDS: dict[str, MasterConstructor] = {"omni": _omni, "sim": _sim, "replay": _replay}


def _usage(kinds: Mapping[str, MasterConstructor]) -> str:
    return ", ".join("replay:FILE" if k == "replay" else k for k in kinds)


def open_master(spec: str, *, clock: Clock,
                extra_kinds: Mapping[str, MasterConstructor] | None = None,
                **options: Any) -> Master:
    """Open the master ``spec`` (``kind`` or ``kind:ARG``) on ``clock``."""
    kinds = {**BUILTIN_KINDS, **(extra_kinds or {})}
    if not isinstance(spec, str) or not spec.strip():
        raise MasterInputError(f"no master given; choose one of {_usage(kinds)}")
    kind, sep, arg = spec.strip().partition(":")
    make = kinds.get(kind)
    if make is None:
        raise MasterInputError(
            f"unknown master {spec!r}; choose one of {_usage(kinds)}")
    return make(arg if sep else None, clock=clock, **options)
