"""``open_master``: the kinds of ``--master``, their arguments and options, its errors."""

from __future__ import annotations

import sys

import numpy as np
import pytest

from hardware.masters import (
    BUILTIN_KINDS,
    MasterInputError,
    MasterUnavailableError,
    ReplayMaster,
    SimOmni,
    open_master,
    write_replay_csv,
)
from modelctl.clock import SimClock
from modelctl.seams import DEADMAN, MasterState


def test_sim_with_options():
    clock = SimClock(start=1.0)
    m = open_master("sim", clock=clock, seed=3, realistic=True)
    assert isinstance(m, SimOmni) and m.quantum > 0
    assert m.read().time == 1.0


def test_replay_with_a_file_and_options(tmp_path):
    path = tmp_path / "r.csv"
    write_replay_csv(path, [(0.0, np.zeros(6), DEADMAN), (1.0, np.ones(6), 0)])
    m = open_master(f"replay:{path}", clock=SimClock(), loop=True)
    assert isinstance(m, ReplayMaster) and m.loop and m.path == path
    assert m.read().deadman


def test_omni_without_the_library_says_what_to_install(monkeypatch):
    monkeypatch.setitem(sys.modules, "pyOpenHaptics", None)
    with pytest.raises(MasterUnavailableError, match=r"pip install modelctl\[omni\]"):
        open_master("omni", clock=SimClock())
    with pytest.raises(MasterUnavailableError, match="pyOpenHaptics is missing"):
        open_master("omni:Right Omni", clock=SimClock(), elbow="relative")


@pytest.mark.parametrize(("spec", "options", "match"), [
    ("", {}, "no master given; choose one of omni, sim, replay:FILE"),
    ("  ", {}, "no master given"),
    ("joystick", {}, "unknown master 'joystick'; choose one of omni, sim, replay:FILE"),
    ("Sim", {}, "unknown master 'Sim'"),
    ("sim:fast", {}, "master 'sim' takes no argument, got 'sim:fast'"),
    ("replay", {}, r"master 'replay' needs a file: write 'replay:FILE'"),
    ("replay:", {}, r"master 'replay' needs a file"),
    ("sim", {"elbow": "relative"}, "master 'sim' does not take the option.s. elbow; it takes "
                                   "theta, buttons"),
    ("replay:x.csv", {"seed": 1}, "master 'replay' does not take the option.s. seed; it "
                                  "takes loop$"),
    ("omni", {"loop": True}, "master 'omni' does not take the option.s. loop; it takes "
                             "device_name, elbow"),
    ("omni:Left", {"device_name": "x"}, "master 'omni' does not take the option.s. "
                                        "device_name; it takes elbow"),
])
def test_errors_are_one_line(spec, options, match):
    with pytest.raises(MasterInputError, match=match) as info:
        open_master(spec, clock=SimClock(), **options)
    assert "\n" not in str(info.value)


def test_missing_replay_file(tmp_path):
    with pytest.raises(MasterInputError, match="cannot read the replay file"):
        open_master(f"replay:{tmp_path / 'none.csv'}", clock=SimClock())


class Scripted:
    n_joints = 6

    def __init__(self, arg, clock, speed=1.0):
        self.arg, self.clock, self.speed = arg, clock, speed

    def read(self) -> MasterState:
        return MasterState(self.clock.now(), np.zeros(6), 0)

    def close(self) -> None: ...


def test_extra_kinds_are_registered_without_editing_the_module():
    clock = SimClock()
    extra = {"scripted": lambda arg, *, clock, **o: Scripted(arg, clock, **o)}
    m = open_master("scripted:circle", clock=clock, extra_kinds=extra, speed=2.0)
    assert isinstance(m, Scripted) and m.arg == "circle" and m.speed == 2.0
    assert open_master("scripted", clock=clock, extra_kinds=extra).arg is None
    with pytest.raises(MasterInputError, match="choose one of omni, sim, replay:FILE, scripted"):
        open_master("nope", clock=clock, extra_kinds=extra)
    # the built-ins are unchanged
    assert set(BUILTIN_KINDS) == {"omni", "sim", "replay"}
    assert isinstance(open_master("sim", clock=clock, extra_kinds=extra), SimOmni)
