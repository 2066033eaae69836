"""Everything compiled is compiled before the first deadline: no numba kernel gains a
signature during the cycles of a session (on a fresh install a first use compiles, or at
least loads from the cache, mid-session: 0.37-0.48 s in one cycle, a deadline halt on the
real clock). The shipped session with each strategy, and with force feedback, the damper,
the QP layer (each case sees only what the cases before it in this process did not
compile)."""

from __future__ import annotations

import sys

import pytest
from numba.core.registry import CPUDispatcher

from modelctl.loop.session import SessionOptions, build_session
from modelctl.loop.teleop import TeleopLoop


def _signatures() -> dict[str, int]:
    """Every numba dispatcher of modelctl's and the strategies' modules: its compiled
    signatures."""
    out = {}
    for name, mod in list(sys.modules.items()):
        if not name.startswith(("modelctl", "strategies", "hardware")) or mod is None:
            continue
        for attr, obj in list(vars(mod).items()):
            if isinstance(obj, CPUDispatcher):
                out[f"{name}.{attr}"] = len(obj.signatures)
    return out


@pytest.mark.parametrize("opts", [
    {},
    {"strategy": "bpsc"},
    {"strategy": "hybrid"},
    {"feedback": True},
    {"damper": True},
    {"damper": True, "qp": True},
    {"strategy": "cartesian", "feedback": True},
], ids=["ppc", "bpsc", "hybrid", "feedback", "damper", "damper-qp", "cartesian"])
def test_nothing_compiles_during_the_cycles(opts, monkeypatch) -> None:
    before: dict[str, int] = {}
    cycles = TeleopLoop._cycles

    def snapshot_then_run(self, duration):
        before.update(_signatures())
        return cycles(self, duration)

    monkeypatch.setattr(TeleopLoop, "_cycles", snapshot_then_run)
    with build_session(SessionOptions(run_dir=None, duration=25.0, **opts)) as s:
        summary = s.run()
    assert before, "no session ran"
    after = _signatures()
    grown = {k: (before.get(k, 0), v) for k, v in after.items() if v > before.get(k, 0)}
    assert not grown, f"compiled during the cycles: {grown}"
    assert summary["cycles"] > 2000
